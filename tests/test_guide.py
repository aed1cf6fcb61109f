"""The guide: docs/guide/task-files.md documents every key the task-file readers accept."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "docs" / "guide" / "task-files.md"

#: Where each reader's set of allowed keys is documented: (file, the set's name) -> the reference's heading.
SECTIONS = {
    ("lietraj/tasks.py", "_TOP_KEYS"): "Top level",
    ("lietraj/tasks.py", "_PHASE_KEYS"): "`[[phases]]`",
    ("lietraj/tasks.py", "_HINT_KEYS"): "`[orientation_hint]`",
    ("lietraj/tasks.py", "_SUCCESS_KEYS"): "`[success]`",
    ("lietraj/tasks.py", "_LIMIT_KEYS"): "`[joint_limits]`",
    ("lietraj/flip.py", "_FLIP_KEYS"): "`[flip]`",
    ("lietraj/task_terrain.py", "_TERRAIN_KEYS"): "`[terrain]`",
    ("lietraj/task_terrain.py", "_BLOCK_KEYS"): "`[[terrain.blocks]]`",
    ("lietraj/task_terrain.py", "_MAP_KEYS"): "`[terrain.height_map]`",
    ("lietraj/robot_spec.py", "_KEYS"): "`[robot]`: a robot of your own",
    ("lietraj/robot_spec.py", "_STANCE_KEYS"): "`stance = { srdf, state }`",
    ("lietraj/robot_spec.py", "_POINT_KEYS"): "A point of `[robot.contacts]`",
}


def key_sets(source: str) -> dict[str, set[str]]:
    """Every set of string literals the source assigns to a name ending in KEYS, at module level or in a
    function: the readers' allowed keys, found without importing (nor editing) the readers."""
    found = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            value = node.value
            if isinstance(value, ast.Call) and getattr(value.func, "id", None) in ("set", "frozenset") and value.args:
                value = value.args[0]
            if not isinstance(value, ast.Set) or not all(isinstance(e, ast.Constant) and isinstance(e.value, str) for e in value.elts):
                continue
            for target in targets:
                if isinstance(target, ast.Name) and target.id.endswith("KEYS"):
                    found[target.id] = {e.value for e in value.elts}
    return found


def documented(text: str) -> dict[str, dict[str, list[str]]]:
    """heading -> {key: the row's cells} of the tables under each heading of the reference."""
    sections: dict[str, dict[str, list[str]]] = {}
    heading = None
    for line in text.splitlines():
        if match := re.match(r"#{2,3} (.+)", line):
            heading = match.group(1).strip()
            sections[heading] = {}
        elif heading and (match := re.match(r"\| `([^`]+)` \|", line)):
            cells = [cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]]
            sections[heading][match.group(1)] = cells
    return sections


def accepted() -> dict[tuple[str, str], set[str]]:
    return {(file, name): keys for file in sorted({f for f, _ in SECTIONS})
            for name, keys in key_sets((ROOT / file).read_text()).items()}


def test_the_key_finder_reads_local_and_module_sets():
    source = 'A_KEYS = {"x", "y"}\ndef f():\n    b_keys: set[str] = frozenset({"z"})\n    LOCAL_KEYS = {"w"}\nOTHER = {"v"}\n'
    assert key_sets(source) == {"A_KEYS": {"x", "y"}, "LOCAL_KEYS": {"w"}}
    text = "## A\n\n| key | type |\n|---|---|\n| `x` | float |\n\n### B\n\n| `y` | a \\| b |\n"
    assert documented(text) == {"A": {"x": ["`x`", "float"]}, "B": {"y": ["`y`", "a \\| b"]}}


def test_every_reader_key_set_has_a_section():
    sets = accepted()
    assert set(sets) == set(SECTIONS), (
        f"key sets without a section of {REFERENCE.name}: {sorted(set(sets) - set(SECTIONS))}; "
        f"sections whose key set is gone: {sorted(set(SECTIONS) - set(sets))}")
    assert all(sets.values())


@pytest.mark.parametrize("where", sorted(SECTIONS), ids=lambda where: f"{where[0]}:{where[1]}")
def test_every_accepted_key_is_in_the_reference(where):
    keys = accepted().get(where, set())
    sections = documented(REFERENCE.read_text())
    heading = SECTIONS[where]
    assert heading in sections, f"{REFERENCE.name} has no heading {heading!r}"
    missing = sorted(keys - set(sections[heading]))
    assert not missing, f"{REFERENCE.name}, {heading}: no row for {missing} (accepted by {where[0]}, {where[1]})"
    for key, cells in sections[heading].items():
        assert len(cells) == 6, f"{heading} {key}: a row has 6 cells (key, type, unit, default, example, what it adds)"
        assert all(cells[i] for i in (1, 3, 4, 5)), f"{heading} {key}: type, default, example and what it adds are all given"


def test_every_python_keyword_is_in_the_names_table():
    """docs/guide/python-api.md's "One concept, its names" lists every parameter of the three problem functions,
    and every field of the option objects as ``Object.field``."""
    import dataclasses
    import inspect

    from lietraj import Costs, Formulation, Target, build_problem
    from lietraj.run import run_task
    from lietraj.tasks import load_problem

    text = (ROOT / "docs" / "guide" / "python-api.md").read_text()
    table = text[text.index("## One concept, its names"):]
    python_cells = [row.split("|")[3] for row in table.splitlines() if row.startswith("| ") and row.count("|") >= 5]
    dotted = {word for span in re.findall(r"`([^`]+)`", " ".join(python_cells)) for word in re.findall(r"[\w.]+", span)}
    named = dotted | {part for word in dotted for part in word.split(".")}
    skip = {"task", "ipopt_options"}  # the task file itself (a column of its own); Ipopt options: "keyword arguments"
    for function in (build_problem, load_problem, run_task):
        missing = [p for p in inspect.signature(function).parameters if p not in named | skip]
        assert not missing, f"{function.__name__}: {missing} missing from the names table"
    for group in (Target, Costs, Formulation):
        missing = [f"{group.__name__}.{f.name}" for f in dataclasses.fields(group) if f"{group.__name__}.{f.name}" not in dotted]
        assert not missing, f"{missing} missing from the names table"


def test_the_reference_gives_the_option_objects_defaults():
    """docs/guide/task-files.md's default of each key that is a field of an option object is that field's default."""
    import dataclasses
    import json

    from lietraj import Costs, Formulation, Target

    rows = documented(REFERENCE.read_text())["Top level"]
    keys = {"displacement": "target_displacement"}
    for group in (Target, Costs, Formulation):
        for field in dataclasses.fields(group):
            if field.default is None:  # (Target.rotation: one of three keys, "not turned")
                continue
            key = keys.get(field.name, field.name)
            assert rows[key][3] == f"`{json.dumps(field.default)}`", f"{key}: {rows[key][3]} against {group.__name__}'s {field.default!r}"
