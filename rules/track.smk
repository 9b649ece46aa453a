# Tracking (paper Sections 3.2-3.4): RAWFL and Step A, the marker selection, Step B.
#
#   results/<seq>/<method>/<variant>/motion.npz      variant rawfl | step_a | step_b
#   results/<seq>/<method>/markers/markers.json      (+ segmentation.npz)
#   results/<seq>/<method>/step_b/meshes/            one PLY per frame
#
# <method> is a flow method of meshtrack.imaging.flow; the cached frame-to-frame flows of
# the flow stage serve the first iteration of every frame pair.
# Their inputs: WF.track_inputs; the model of frame 0 they start from: WF.rest_mesh. A method
# that flow.max_frames limits tracks its first N frames only (params.frames: WF.method_frames).


rule track:
    """RAWFL or Step A over the sequence (the frames the method is used on) with one flow method."""
    input:
        unpack(lambda w: WF.track_inputs(w.seq, w.method)),
    output:
        "results/{seq}/{method}/{variant}/motion.npz",
    wildcard_constraints:
        method="|".join(FLOW_METHODS),
        variant="rawfl|step_a",
    params:
        variant=lambda w: w.variant,
        dataset=lambda w, input: dataset_of(input.dataset),
        silhouettes=lambda w, input: frames_folder(input.silhouettes),
        flows=lambda w, input: frames_folder(input.flows),
        flow=lambda w: stage_params(w.seq, "flow")[w.method],
        frames=lambda w: WF.method_frames(w.seq, w.method),
        track=lambda w: stage_params(w.seq, "track"),
    log:
        "logs/{seq}/{method}/{variant}/track.log",
    benchmark:
        "benchmarks/{seq}/{method}/{variant}/track.tsv"
    threads: res("track", "threads", 2)
    resources:
        mem_mb=res("track", "mem_mb", 6000),
        runtime=res("track", "runtime", 600),
    script:
        "../workflow_scripts/track.py"


rule markers:
    """Curvature-based candidates on the aligned scan, eqs. 1 and 2 on Step A's motion."""
    input:
        dataset=lambda w: dataset_marker(w.seq),
        check=lambda w: checked(w.seq),
        aligned=lambda w: WF.rest_mesh(w.seq),
        motion="results/{seq}/{method}/step_a/motion.npz",
        silhouettes=lambda w: WF.method_silhouette_paths(w.seq, w.method),
    output:
        markers="results/{seq}/{method}/markers/markers.json",
        segmentation="results/{seq}/{method}/markers/segmentation.npz",
    wildcard_constraints:
        method="|".join(FLOW_METHODS),
    params:
        dataset=lambda w, input: dataset_of(input.dataset),
        silhouettes=lambda w, input: frames_folder(input.silhouettes),
        markers=lambda w: stage_params(w.seq, "markers"),
    log:
        "logs/{seq}/{method}/markers.log",
    benchmark:
        "benchmarks/{seq}/{method}/markers.tsv"
    threads: res("markers", "threads", 1)
    resources:
        mem_mb=res("markers", "mem_mb", 3000),
        runtime=res("markers", "runtime", 60),
    script:
        "../workflow_scripts/markers.py"


rule track_step_b:
    """Step B: flow-driven Laplacian tracking from the selected markers."""
    input:
        unpack(lambda w: WF.track_inputs(w.seq, w.method)),
        markers="results/{seq}/{method}/markers/markers.json",
    output:
        motion="results/{seq}/{method}/step_b/motion.npz",
        meshes=directory("results/{seq}/{method}/step_b/meshes"),
    wildcard_constraints:
        method="|".join(FLOW_METHODS),
    params:
        variant="step_b",
        dataset=lambda w, input: dataset_of(input.dataset),
        silhouettes=lambda w, input: frames_folder(input.silhouettes),
        flows=lambda w, input: frames_folder(input.flows),
        flow=lambda w: stage_params(w.seq, "flow")[w.method],
        frames=lambda w: WF.method_frames(w.seq, w.method),
        track=lambda w: stage_params(w.seq, "track"),
        step_b=lambda w: stage_params(w.seq, "step_b"),
    log:
        "logs/{seq}/{method}/step_b/track.log",
    benchmark:
        "benchmarks/{seq}/{method}/step_b/track.tsv"
    threads: res("track", "threads", 2)
    resources:
        mem_mb=res("track", "mem_mb", 6000),
        runtime=res("track", "runtime", 600),
    script:
        "../workflow_scripts/track.py"
