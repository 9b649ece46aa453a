"""The workflow's view of its configuration (used by rules/common.smk).

Free of Snakemake: it takes the validated config dict and the schema. It knows
where each sequence's dataset lives, which cameras and frames it has (at DAG
build time: from the synthetic settings, or from the dataset's sequence.yaml),
and merges per-sequence stage overrides over the top-level sections.
"""

from __future__ import annotations

import copy
import difflib
import re
from pathlib import Path

import yaml

from meshtrack.errors import DatasetError, MeshtrackError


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
        return str(Path(self.dataset_dir(seq)) / "sequence.yaml")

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
        function of the job's wildcards as Snakemake accepts for threads and resources)."""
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
