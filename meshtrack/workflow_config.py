"""The workflow's view of its configuration (used by rules/common.smk).

Free of Snakemake: it takes the validated config dict and the schema. It knows
where each sequence's dataset lives, which cameras and frames it has (at DAG
build time: from the synthetic settings, or from the dataset's sequence.yaml),
and merges per-sequence stage overrides over the top-level sections.
"""
from __future__ import annotations

import copy
import re
from pathlib import Path

import yaml

from .errors import DatasetError, MeshtrackError


def deep_merge(base: dict, over: dict) -> dict:
    """A copy of ``base`` with ``over`` merged in (nested dicts merged, rest replaced)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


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
        from .ingest import input_files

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
        try:
            jsonschema.validate(section, sub)
        except jsonschema.ValidationError as exc:
            where = "/".join(str(p) for p in exc.absolute_path)
            raise MeshtrackError(f"config: sequences.{seq}.{stage}{'.' + where if where else ''}: "
                                 f"{exc.message}") from None

    def validate_overrides(self) -> None:
        """Validate every sequence's stage overrides now (not only when a job needs them),
        so a bad value fails before anything runs, naming sequences.<seq>.<stage>.<key>."""
        for seq in self.sequences:
            for stage, over in self.entry(seq).items():
                if stage != "path" and isinstance(over, dict) and over:
                    self.stage_params(seq, stage)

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
            raise MeshtrackError(f"config: resources.{unknown[0]}: there is no rule {unknown[0]!r} "
                                 f"(rules: {', '.join(sorted(known))})")

    # ------------------------------------------------------------ cameras and frames
    def _info(self, seq: str) -> dict:
        """cameras and frames of a sequence, known when the DAG is built."""
        if seq in self._info_cache:
            return self._info_cache[seq]
        if self.is_synthetic(seq):
            syn = self.stage_params(seq, "synthetic")
            n_cam = int(syn.get("cameras", {}).get("count", 8)) if isinstance(syn.get("cameras"), dict) \
                else int(syn.get("cameras", 8))
            info = {"cameras": [f"cam{k:02d}" for k in range(n_cam)], "frames": int(syn.get("frames", 1))}
        elif self.is_capture(seq):
            from .ingest import cameras_and_frames

            info = cameras_and_frames(self.stage_params(seq, "capture"), self.dataset_dir(seq))
        else:
            path = Path(self.dataset_marker(seq))
            if not path.is_file():
                raise DatasetError(path, f"sequence {seq!r}: sequence.yaml not found; is "
                                         f"sequences.{seq}.path right?")
            data = yaml.safe_load(path.read_text()) or {}
            if "cameras" not in data or "frames" not in data:
                raise DatasetError(path, "lacks cameras or frames")
            info = {"cameras": list(data["cameras"]), "frames": int(data["frames"])}
        self._info_cache[seq] = info
        return info

    def cameras(self, seq: str) -> list[str]:
        return self._info(seq)["cameras"]

    def num_frames(self, seq: str) -> int:
        return self._info(seq)["frames"]

    def frames(self, seq: str) -> list[str]:
        return [f"{t:06d}" for t in range(self.num_frames(seq))]
