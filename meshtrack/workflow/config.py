"""The workflow's view of its configuration (used by rules/common.smk).

Free of Snakemake: it takes the validated config dict and the schema. It knows
where each sequence's dataset lives, which cameras and frames it has (at DAG
build time: from the synthetic settings, or from the dataset's sequence.yaml),
and merges per-sequence stage overrides over the top-level sections. It also
names the files the rules read and write (the DAG's paths) and what the default
target asks for, so that rules/*.smk hold rules only.
"""

from __future__ import annotations

import copy
import difflib
import os
import re
from pathlib import Path

import yaml

from meshtrack.errors import DatasetError, MeshtrackError

# The variants of the track stage: rule track makes rawfl and step_a, rule track_step_b step_b.
TRACK_VARIANTS = ("rawfl", "step_a", "step_b")


def deep_merge(base: dict, over: dict) -> dict:
    """A copy of ``base`` with ``over`` merged in (nested dicts merged, rest replaced)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def nearest(name: str, choices) -> str:
    """' (did you mean X?)' for the closest of ``choices`` to ``name``, or ''."""
    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _choices(names) -> str:
    names = sorted(str(n) for n in names)
    return ", ".join(names) if len(names) <= 20 else f"{len(names)} keys, see config/schema.yaml"


def _short(value, limit: int = 80) -> str:
    r = repr(value)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def rule_suffixes(sequences) -> dict[str, str]:
    """The rule-name suffix of every sequence (rules flow_<suffix>, silhouettes_<suffix>): the name
    with each character other than a letter, digit or underscore turned into an underscore.

    Two sequences that would share a suffix (``walk-1`` and ``walk_1``) would share their rules'
    names; that is refused with a MeshtrackError naming both.
    """
    out: dict[str, str] = {}
    owner: dict[str, str] = {}
    for seq in sequences:
        suffix = re.sub(r"[^A-Za-z0-9_]", "_", str(seq))
        if suffix in owner:
            raise MeshtrackError(
                f"config: sequences {owner[suffix]!r} and {seq!r} both give the rule names *_{suffix} "
                "(every character other than a letter, digit or underscore becomes an underscore): rename one"
            )
        owner[suffix] = seq
        out[seq] = suffix
    return out


def dataset_of(marker: str | Path) -> str:
    """The dataset folder whose sequence.yaml is ``marker`` (a rule's dataset param, from its input)."""
    return str(Path(marker).parent)


def frames_folder(files) -> str | None:
    """The folder of ``<folder>/<camera>/<frame>.<ext>`` files (a rule's folder param, from its
    inputs), or None when there are none."""
    files = list(files)
    return str(Path(files[0]).parent.parent) if files else None


def schema_error_line(err, prefix: str = "") -> str:
    """One line for a jsonschema ValidationError: the dotted key, what is wrong, and for an
    unknown key the nearest valid one (never the schema itself)."""
    parts = [prefix] if prefix else []
    parts += [str(p) for p in err.absolute_path]
    where = ".".join(parts)
    if err.validator == "additionalProperties" and isinstance(err.instance, dict):
        allowed = list(err.schema.get("properties", {}))
        unknown = sorted(k for k in err.instance if k not in allowed)
        if unknown and allowed:
            key = unknown[0]
            return (
                f"config: {where + '.' if where else ''}{key}: unknown key{nearest(key, allowed)}; "
                f"valid keys here: {_choices(allowed)}"
            )
    if err.validator == "oneOf" and len(parts) >= 2 and parts[-2] == "sequences" and not prefix:
        return f"config: {where}: give either path (a dataset folder) or synthetic (its settings), not both"
    if err.validator == "enum":
        return (
            f"config: {where}: {_short(err.instance)} is not a valid choice{nearest(err.instance, err.validator_value)}"
            f"; choices: {', '.join(map(str, err.validator_value))}"
        )
    msg = err.message.replace("\n", " ")
    if len(msg) > 200:
        msg = msg[:197] + "..."
    return f"config: {where or '(top level)'}: {msg}"


def config_problem(config: dict, schema_path: str | Path) -> str | None:
    """The first problem of ``config`` against the schema as one line, or None."""
    import jsonschema

    schema = yaml.safe_load(Path(str(schema_path)).read_text())
    cls = jsonschema.validators.validator_for(schema)
    err = jsonschema.exceptions.best_match(cls(schema).iter_errors(config))
    return None if err is None else schema_error_line(err)


class WorkflowConfig:
    def __init__(self, config: dict, schema_path: str | Path, datasets_dir: str = "datasets"):
        self.config = config
        self.schema = yaml.safe_load(Path(str(schema_path)).read_text())
        self.datasets_dir = datasets_dir
        self._info_cache: dict[str, dict] = {}
        self._resource_names: set[str] = set()

    # ------------------------------------------------------------ sequences
    @property
    def sequences(self) -> list[str]:
        return list(self.config["sequences"])

    @property
    def escaped_sequences(self) -> list[str]:
        return [re.escape(s) for s in self.sequences]

    def entry(self, seq: str) -> dict:
        try:
            return self.config["sequences"][seq]
        except KeyError:
            raise MeshtrackError(f"sequence {seq!r} is not in the config (known: {self.sequences})")

    def is_synthetic(self, seq: str) -> bool:
        return "synthetic" in self.entry(seq)

    def synthetic_sequences(self) -> list[str]:
        return [s for s in self.sequences if self.is_synthetic(s)]

    def is_capture(self, seq: str) -> bool:
        return "capture" in self.entry(seq)

    def capture_sequences(self) -> list[str]:
        return [s for s in self.sequences if self.is_capture(s)]

    def capture_inputs(self, seq: str) -> list[str]:
        """Every file a capture's ingest reads (so that changing one re-runs it)."""
        from meshtrack.data.ingest import input_files

        return [str(p) for p in input_files(self.stage_params(seq, "capture"))]

    def dataset_dir(self, seq: str) -> str:
        e = self.entry(seq)
        return str(Path(self.datasets_dir) / seq) if ("synthetic" in e or "capture" in e) else str(e["path"])

    def dataset_marker(self, seq: str) -> str:
        """The file that stands for a sequence's dataset in the DAG: its sequence.yaml."""
        return str(Path(self.dataset_dir(seq)) / "sequence.yaml")

    def sequence_pattern(self, sequences) -> str:
        """A wildcard constraint matching exactly ``sequences`` (nothing when there are none)."""
        return "|".join(re.escape(s) for s in sequences) or "(?!)"

    # ------------------------------------------------------------ parameters
    def stage_params(self, seq: str, stage: str) -> dict:
        """Top-level ``stage`` section deep-merged with the sequence's overrides,
        validated against the stage's schema."""
        base = self.config.get(stage, {})
        over = self.entry(seq).get(stage, {})
        merged = deep_merge(base, over)
        if over:
            self._validate_section(stage, merged, seq)
        return merged

    def _validate_section(self, stage: str, section: dict, seq: str) -> None:
        import jsonschema

        sub = self.schema.get("properties", {}).get(stage)
        if sub is None:
            return
        err = jsonschema.exceptions.best_match(jsonschema.validators.validator_for(sub)(sub).iter_errors(section))
        if err is not None:
            raise MeshtrackError(schema_error_line(err, f"sequences.{seq}.{stage}"))

    def validate_overrides(self) -> None:
        """Validate every sequence's stage overrides now (not only when a job needs them),
        so a bad value fails before anything runs, naming sequences.<seq>.<stage>.<key>."""
        for seq in self.sequences:
            for stage, over in self.entry(seq).items():
                if stage != "path" and isinstance(over, dict) and over:
                    self.stage_params(seq, stage)

    # ------------------------------------------------------------ names
    def check_names(self, flow_methods) -> None:
        """Every config value that names something (a method, a camera, a frame, a reference)
        names something that exists; MeshtrackError with the valid choices otherwise.

        Reads every sequence's sequence.yaml (through the dataset reader) for its cameras
        and frames, so a bad one fails here, before anything runs.
        """
        flow_methods = sorted(flow_methods)
        for seq in self.sequences:
            cams, n = self.cameras(seq), self.num_frames(seq)
            motions = self.stage_params(seq, "evaluate").get("motions", {})  # keys: the schema's pattern
            methods = sorted(set(flow_methods) | {str(k).partition("/")[0] for k in motions})

            def one_of(key, value, choices, what, seq=seq):
                if value not in choices:
                    key = self._where(seq, key)
                    raise MeshtrackError(
                        f"config: {key}: {value!r} is not {what}{nearest(value, choices)}; "
                        f"choices: {', '.join(map(str, choices))}"
                    )

            report = self.stage_params(seq, "report")
            for m in report.get("methods", []):
                one_of("report.methods", m, methods, "a flow method (or a method of evaluate.motions)")
            for key in ("cameras", "video_cameras"):
                for c in report.get(key, []):
                    one_of(f"report.{key}", c, cams, f"a camera of sequence {seq!r}")
            bad = [f for f in report.get("frames", []) if not -n <= f < n]
            if bad:
                raise MeshtrackError(
                    f"config: {self._where(seq, 'report.frames')}: frame(s) {bad} outside sequence {seq!r}'s "
                    f"{n} frames (0..{n - 1}, or -{n}..-1 from the end)"
                )
            refine = self.stage_params(seq, "refine")
            one_of("refine.method", refine.get("method"), flow_methods, "a flow method")
            table1 = self.stage_params(seq, "table1")
            one_of("table1.reference", table1.get("reference"), methods, "a flow method")
            for m in table1.get("methods", []):
                one_of("table1.methods", m, methods, "a flow method (or a method of evaluate.motions)")

    def _where(self, seq: str, key: str) -> str:
        """``stage.key``, or ``sequences.<seq>.stage.key`` when the sequence overrides it."""
        stage, _, name = key.partition(".")
        over = self.entry(seq).get(stage, {})
        return f"sequences.{seq}.{key}" if isinstance(over, dict) and name in over else key

    # ------------------------------------------------------------ resources
    def resource(self, rule: str, key: str, default):
        """``resources.<rule>.<key>`` of the config, else ``default`` (a number, or a
        function of the job's wildcards as Snakemake accepts for threads and resources).

        Each rule asks for its threads, mem_mb and runtime through this (rules/common.smk: res),
        the defaults sized at the paper's scale (bench/size_resources.py turns a measured run's
        benchmarks into them). A default may be a function of the wildcards (e.g. runtime growing
        with num_frames). A rule with many small jobs (per camera, per frame chunk) also declares
        a group of its own name, so that a cluster profile can bundle them (profiles/slurm:
        group-components).
        """
        self._resource_names.add(rule)
        return self.config.get("resources", {}).get(rule, {}).get(key, default)

    def check_resource_rules(self, rule_names) -> None:
        """A ``resources.<rule>`` naming no rule is a typo that would silently do nothing."""
        known = set(rule_names) | self._resource_names  # names asked for through res()
        unknown = sorted(set(self.config.get("resources", {})) - known)
        if unknown:
            raise MeshtrackError(
                f"config: resources.{unknown[0]}: there is no rule {unknown[0]!r} (rules: {', '.join(sorted(known))})"
            )

    # ------------------------------------------------------------ cameras and frames
    def _info(self, seq: str) -> dict:
        """cameras and frames of a sequence, known when the DAG is built."""
        if seq in self._info_cache:
            return self._info_cache[seq]
        if self.is_synthetic(seq):
            syn = self.stage_params(seq, "synthetic")
            n_cam = (
                int(syn.get("cameras", {}).get("count", 8))
                if isinstance(syn.get("cameras"), dict)
                else int(syn.get("cameras", 8))
            )
            info = {"cameras": [f"cam{k:02d}" for k in range(n_cam)], "frames": int(syn.get("frames", 1))}
        elif self.is_capture(seq):
            from meshtrack.data.ingest import cameras_and_frames

            info = cameras_and_frames(self.stage_params(seq, "capture"), self.dataset_dir(seq))
        else:
            from meshtrack.data.dataset import SequenceInfo

            path = Path(self.dataset_marker(seq))
            if not path.is_file():
                raise DatasetError(path, f"sequence {seq!r}: sequence.yaml not found; is sequences.{seq}.path right?")
            data = SequenceInfo.read(path)  # the dataset reader's own validation
            info = {"cameras": list(data.cameras), "frames": data.frames}
        self._info_cache[seq] = info
        return info

    def cameras(self, seq: str) -> list[str]:
        return self._info(seq)["cameras"]

    def num_frames(self, seq: str) -> int:
        return self._info(seq)["frames"]

    def frames(self, seq: str) -> list[str]:
        return [f"{t:06d}" for t in range(self.num_frames(seq))]

    # ------------------------------------------------------------ paths of the DAG
    def checked(self, seq: str) -> str:
        """The check stage's summary: an input of every rule that reads the dataset, so that
        nothing (flow, silhouettes, ...) starts before the dataset passed the door."""
        return f"results/{seq}/check.json"

    def silhouette_paths(self, seq: str, cams=None, frames=None) -> list[str]:
        """The silhouettes stage's PNGs of a sequence (all cameras and frames unless given)."""
        cams = self.cameras(seq) if cams is None else cams
        frames = self.frames(seq) if frames is None else frames
        return [f"results/{seq}/silhouettes/{c}/{f}.png" for c in cams for f in frames]

    def method_silhouette_paths(self, seq: str, method: str, cams=None) -> list[str]:
        """The silhouettes of the frames the flow method ``method`` is used on (method_frames),
        all cameras unless given."""
        return self.silhouette_paths(seq, cams, self.frames(seq)[: self.method_frames(seq, method)])

    def rest_mesh(self, seq: str) -> str:
        """The model of frame 0 the tracking stages start from: refined, or the aligned scan."""
        if self.stage_params(seq, "refine")["enabled"]:
            return f"results/{seq}/align/scan_refined.ply"
        return f"results/{seq}/align/scan_aligned.ply"

    # frame limits (flow.max_frames)
    def method_frames(self, seq: str, method: str) -> int:
        """How many leading frames of ``seq`` the flow method ``method`` is used on: its
        ``flow.max_frames`` entry (a meshtrack addition, so that an expensive method tracks the
        first N frames while the others track all), capped at the sequence's length; every
        frame when the method has no entry."""
        n = self.num_frames(seq)
        limit = (self.stage_params(seq, "flow").get("max_frames") or {}).get(method)
        return n if limit is None else min(int(limit), n)

    def limited_methods(self, seq: str, methods) -> list[str]:
        """Those of ``methods`` that ``flow.max_frames`` limits to fewer frames than ``seq`` has."""
        return [m for m in methods if self.method_frames(seq, m) < self.num_frames(seq)]

    def flow_rule_groups(self, seq: str, methods) -> list[tuple[str, list[str], list[str]]]:
        """The flow rules of a sequence as (name suffix, methods, frames a flow starts from): one
        for every method that tracks the whole sequence (suffix ''), one per method that
        ``flow.max_frames`` limits (suffix ``__<method>``, its frames only); a group whose
        methods have no frame pair is left out."""
        limited = self.limited_methods(seq, methods)
        groups = [("", [m for m in methods if m not in limited], self.flow_frames(seq))]
        groups += [(f"__{m}", [m], self.flow_frames(seq, m)) for m in limited]
        return [g for g in groups if g[1] and g[2]]

    # flow
    def flow_frames(self, seq: str, method: str | None = None) -> list[str]:
        """The frames (6-digit strings) a forward flow starts from: 0 .. F-2, or with ``method``
        0 .. N-2 of the N frames that method is used on (method_frames)."""
        n = self.num_frames(seq) if method is None else self.method_frames(seq, method)
        return self.frames(seq)[: max(n - 1, 0)]

    def flow_files(self, seq: str, method: str, cam: str | None = None) -> list[str]:
        """Every flow file of a method for a sequence (or one camera of it): the frame pairs of
        the frames the method is used on (method_frames)."""
        cams = [cam] if cam is not None else self.cameras(seq)
        frames = self.flow_frames(seq, method)
        return [f"results/{seq}/flow/{method}/{c}/{f}.exr" for c in cams for f in frames]

    def flow_methods(self, seq: str) -> list[str]:
        """The methods the default target computes for a sequence (flow.methods)."""
        return list(self.stage_params(seq, "flow")["methods"])

    def has_gt_flow(self, seq: str) -> bool:
        """Synthetic sequences ship ground-truth flow; a dataset on disk if it has ground_truth/flow/."""
        return self.is_synthetic(seq) or (Path(self.dataset_dir(seq)) / "ground_truth" / "flow").is_dir()

    def flow_targets(self) -> list[str]:
        """What the default target asks of the flow stage: epe.json where ground truth exists, else the flows."""
        out = []
        for seq in self.sequences:
            for method in self.flow_methods(seq):
                if len(self.flow_frames(seq, method)) == 0:
                    continue
                out += (
                    [f"results/{seq}/flow/{method}/epe.json"] if self.has_gt_flow(seq) else self.flow_files(seq, method)
                )
        return out

    def flow_benchmarks(self, seq: str, method: str) -> list[str]:
        """The flow stage's benchmark TSVs of a method, one per camera."""
        return [f"benchmarks/{seq}/flow/{method}/{cam}.tsv" for cam in self.cameras(seq)]

    # track
    def track_flow_inputs(self, seq: str, method: str) -> list[str]:
        """The cached flows of the method (the first iteration's), if the config uses them."""
        if self.stage_params(seq, "track")["cached_flow_first_iteration"] and self.num_frames(seq) > 1:
            return self.flow_files(seq, method)
        return []

    def track_inputs(self, seq: str, method: str) -> dict:
        """The inputs of the track rules: dataset, check, the model of frame 0, silhouettes, cached
        flows; the silhouettes and flows of the frames the method is used on (method_frames)."""
        return {
            "dataset": self.dataset_marker(seq),
            "check": self.checked(seq),
            "aligned": self.rest_mesh(seq),
            "silhouettes": self.method_silhouette_paths(seq, method),
            "flows": self.track_flow_inputs(seq, method),
        }

    # evaluate
    def evaluate_params(self, seq: str) -> dict:
        """The evaluate section for a sequence, without the motions map (an input, not a parameter)."""
        return {k: v for k, v in self.stage_params(seq, "evaluate").items() if k != "motions"}

    def motion_override(self, seq: str, method: str, variant: str) -> str | None:
        """The motion evaluate.motions names for (method, variant), or None."""
        return self.stage_params(seq, "evaluate")["motions"].get(f"{method}/{variant}") or None

    def motion_file(self, seq: str, method: str, variant: str) -> str:
        """The motion.npz of (seq, method, variant): evaluate.motions if it names one, else the track stage's."""
        return self.motion_override(seq, method, variant) or f"results/{seq}/{method}/{variant}/motion.npz"

    def motion_available(self, seq: str, method: str, variant: str, is_produced) -> bool:
        """Whether the workflow can provide that motion: configured in evaluate.motions, or
        ``is_produced(path)`` (some rule, the track stage's, makes it)."""
        if self.motion_override(seq, method, variant):
            return True
        return bool(is_produced(self.motion_file(seq, method, variant)))

    def silhouette_dir(self, seq: str) -> str:
        """The folder of <camera>/<frame>.png masks E_ov is measured against (evaluate.silhouettes)."""
        if self.evaluate_params(seq)["silhouettes"] == "ground_truth":
            return os.path.join(self.dataset_dir(seq), "ground_truth", "silhouettes")
        return f"results/{seq}/silhouettes"

    def silhouette_files(self, seq: str) -> list[str]:
        """Every mask of silhouette_dir (each camera, each frame)."""
        base = self.silhouette_dir(seq)
        return [f"{base}/{cam}/{frame}.png" for cam in self.cameras(seq) for frame in self.frames(seq)]

    # report
    def report_params(self, seq: str) -> dict:
        """The report section for a sequence, without methods (which reports exist, not how they look)."""
        return {k: v for k, v in self.stage_params(seq, "report").items() if k != "methods"}

    def report_variant(self, seq: str) -> str:
        """The variant a sequence's report and export show (report.variant)."""
        return self.stage_params(seq, "report")["variant"]

    def report_inputs(self, seq: str, method: str) -> dict:
        """The report rule's inputs: the motion, its evaluation, the dataset, and the masks if shown."""
        v = self.report_variant(seq)
        base = f"results/{seq}/{method}/{v}"
        inputs = {
            "motion": self.motion_file(seq, method, v),
            "metrics": f"{base}/metrics.json",
            "per_frame": f"{base}/per_frame.csv",
            "dataset": self.dataset_marker(seq),
            "check": self.checked(seq),
        }
        if self.report_params(seq)["silhouettes"]:
            inputs["silhouettes"] = self.silhouette_files(seq)
        return inputs

    def report_targets(self, is_produced) -> list[str]:
        """What the default target adds: each sequence's evaluation and report of report.variant for
        every method in report.methods (only those whose motion the workflow can make: the track
        rule, or evaluate.motions; ``is_produced`` as for motion_available)."""
        out = []
        for seq in self.sequences:
            p = self.stage_params(seq, "report")
            for m in p["methods"]:
                if self.motion_available(seq, m, p["variant"], is_produced):
                    out += [f"results/{seq}/{m}/{p['variant']}/metrics.json", f"results/{seq}/{m}/report"]
        return out

    # table 1
    def table1_methods(self, seq: str) -> list[str]:
        """table1.methods, or brox, ba, lk and the other methods the flow section lists."""
        p = self.stage_params(seq, "table1")
        if p["methods"]:
            return list(p["methods"])
        listed = self.stage_params(seq, "flow").get("methods") or []
        listed = list(listed) if isinstance(listed, (list, tuple, dict)) else []
        return list(dict.fromkeys(["brox", "ba", "lk", *listed]))

    def table1_rows(self, seq: str) -> list[dict]:
        """Table 1's rows with the paths of their evaluations (metrics.json, per_frame.csv)."""
        from meshtrack.evaluation.paper_table import table_rows

        rows = table_rows(self.stage_params(seq, "table1")["reference"], self.table1_methods(seq))
        for r in rows:
            base = f"results/{seq}/{r['method']}/{r['variant']}"
            r["metrics"], r["per_frame"] = f"{base}/metrics.json", f"{base}/per_frame.csv"
        return rows
