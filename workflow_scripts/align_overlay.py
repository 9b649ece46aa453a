"""align_overlay: frame 0 of one camera with the aligned scan's contour (meshtrack.imaging.overlay)."""

from meshtrack.data.atomic import write_image
from meshtrack.data.dataset import Dataset, read_mask
from meshtrack.data.mesh import read_mesh
from meshtrack.evaluation.metrics import overlap_by_camera
from meshtrack.imaging.overlay import contour_overlay
from meshtrack.imaging.render import MeshScene
from meshtrack.workflow.runtime import stage

with stage(snakemake.log[0], "align_overlay") as log:
    cam_name = snakemake.wildcards.cam
    ds = Dataset(snakemake.params.dataset, check_frames=False)
    cam = ds.cameras[cam_name]
    V, F = read_mesh(snakemake.input.scan)
    video = read_mask(snakemake.input.mask)
    model = MeshScene(V, F).render(cam).mask
    row = overlap_by_camera([model], [video], [cam_name])[cam_name]
    x, rel = row["xor_pixels"], row["relative"]
    log.info("camera %s: overlap error %.4f (%d pixels disagree)", cam_name, rel, x)
    label = f"{cam_name}  overlap error {rel:.3f}  (green: aligned scan, magenta: silhouette)"
    write_image(snakemake.output[0], contour_overlay(ds.frame(cam_name, 0), model, video, label))
