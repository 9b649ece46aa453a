"""The documents agree with the repository (unit tests, fast, no data).

(a) every repository path that code, rules, README and docs mention exists;
(b) every citation of a section of docs/METHOD.md names a section it has;
(c) the module map of docs/ARCHITECTURE.md names every module of meshtrack/ and nothing else;

Each failure lists every offender with the file and line that mentions it.
"""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Paths the documents may name before they exist (none at present).
PENDING: set[str] = set()

# Folders of generated or installed files, never part of the repository's text.
SKIP_DIRS = {
    ".git",
    ".venv",
    ".snakemake",
    ".pytest_cache",
    ".ruff_cache",
    "__pycache__",
    "node_modules",
    "results",
    "datasets",
    "logs",
    "benchmarks",
}

# Top-level folders whose paths the text names (results/, datasets/, logs/, benchmarks/ are outputs).
TOP = ("docs", "meshtrack", "rules", "workflow_scripts", "bench", "config", "tests", "envs", "profiles")
PATH_RE = re.compile(r"(?<![\w./-])(?:\.\./)?((?:" + "|".join(TOP) + r")/[\w./{}<>*\[\]-]*)")


def repo_files(suffixes=None, names=()):
    """Text files of the repository (outside SKIP_DIRS), optionally by suffix or exact name."""
    out = []
    for p in sorted(REPO.rglob("*")):
        rel = p.relative_to(REPO)
        if any(part in SKIP_DIRS for part in rel.parts) or not p.is_file():
            continue
        if suffixes is None or p.suffix in suffixes or p.name in names:
            out.append(p)
    return out


def read_text(path):
    try:
        return path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError):
        return None


def mentions(files, regex):
    """(match, 'file:line') for every match of ``regex`` (group 1) in ``files``."""
    for f in files:
        text = read_text(f)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for m in regex.finditer(line):
                yield m.group(1), f"{f.relative_to(REPO)}:{n}"


def documented_files():
    """Code, rules, configs, README and docs: every file whose text may name a repository path."""
    return repo_files({".py", ".smk", ".md", ".yaml", ".sh", ".toml"}, names=("Snakefile", "Makefile"))


def test_mentioned_paths_exist():
    """(a) A path like docs/<name>.md or meshtrack/<pkg>/<module>.py named anywhere exists."""
    missing = []
    for raw, where in mentions(documented_files(), PATH_RE):
        path = raw.rstrip(".,:;)`'\"")
        if any(c in path for c in "{}<>*[]") or not path or path in PENDING:
            continue  # a pattern ({wildcards}, <placeholders>, globs), not one file
        if (REPO / path).exists():
            continue
        module, _, name = path.rpartition(".")
        if name.isidentifier() and (REPO / f"{module}.py").is_file():
            continue  # tests/<module>.<function>: a name in that module
        missing.append(f"{path}  ({where})")
    assert not missing, "paths mentioned but missing from the repository:\n" + "\n".join(missing)


def methods_sections():
    """The section ids of docs/METHOD.md: '4' from '## 4. ...', '4b' from '**4b.**', '3.1' from '**3.1.**'."""
    text = (REPO / "docs" / "METHOD.md").read_text(encoding="utf-8")
    ids = set(re.findall(r"^## (\d+)\.", text, flags=re.M))
    ids |= set(re.findall(r"\*\*(\d+[a-z])\.", text))
    ids |= set(re.findall(r"\*\*(\d+\.\d+)\.", text))
    return ids


SECTION = r"\d+(?:\.\d+)?[a-z]?"
CITE_RE = re.compile(r"METHODS(?:\.md)? ((?:" + SECTION + r")(?:(?:, | and |/)" + SECTION + r")*)\b")


def test_methods_citations_name_sections():
    """(b) 'docs/METHOD.md 4b' (also '4a/4b', '1b, 7, 8') names sections docs/METHOD.md has."""
    ids = methods_sections()
    assert {"1", "1a", "1b", "2", "4b", "8"} <= ids, f"docs/METHOD.md's section ids not recognised: {sorted(ids)}"
    unknown = []
    for cited, where in mentions(documented_files(), CITE_RE):
        for n in re.split(r", | and |/", cited):
            # "3.4c": item (c) of section 3.4
            if n not in ids and not (re.fullmatch(r"\d+\.\d+[a-z]", n) and n[:-1] in ids):
                unknown.append(f"METHOD.md {n}  ({where})")
    assert not unknown, f"citations of sections docs/METHOD.md lacks (it has {sorted(ids)}):\n" + "\n".join(unknown)


def test_architecture_module_map_is_complete():
    """(c) docs/ARCHITECTURE.md names every module and subpackage of meshtrack/, and nothing else."""
    text = (REPO / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    named = {m.rstrip("/") for m in re.findall(r"(?<![\w./-])(meshtrack/[\w./-]*[\w/])", text)}
    modules = {p.relative_to(REPO).as_posix() for p in (REPO / "meshtrack").rglob("*.py") if p.name != "__init__.py"}
    modules.add("meshtrack/__init__.py")
    packages = {p.parent.relative_to(REPO).as_posix() for p in (REPO / "meshtrack").rglob("__init__.py")}
    packages.discard("meshtrack")
    absent = sorted((modules | packages) - named - PENDING)
    assert not absent, "modules and subpackages the module map of docs/ARCHITECTURE.md leaves out:\n" + "\n".join(
        absent
    )
    stale = sorted(n for n in named - PENDING if not (REPO / n).exists())
    assert not stale, "docs/ARCHITECTURE.md names what meshtrack/ does not have:\n" + "\n".join(stale)
