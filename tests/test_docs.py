"""docs/algorithm.md maps the paper's equations to code: the functions it names exist, and every equation
magloc computes carries a ``# eq. (N)`` tag in the code (docs/algorithm.md says so)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOT_COMPUTED = {2, 23}  # (2) is not used; (23) is the cost model the bench measures


def _tagged_equations() -> set[int]:
    found: set[int] = set()
    for path in [*ROOT.glob("localizer/*.py"), *ROOT.glob("sessions/*.py")]:
        for line in path.read_text().splitlines():
            if "#" not in line:
                continue
            comment = line.split("#", 1)[1]
            for a, b in re.findall(r"eqs?\. \((\d+)\)(?:–\((\d+)\))?", comment):
                found.update(range(int(a), int(b or a) + 1))
    return found


def test_every_computed_equation_is_tagged_in_the_code() -> None:
    missing = set(range(1, 24)) - NOT_COMPUTED - _tagged_equations()
    assert not missing, f"no '# eq. (N)' comment for equations {sorted(missing)}"


def test_the_functions_named_in_the_equation_map_exist() -> None:
    text = (ROOT / "docs" / "algorithm.md").read_text()
    table = [ln for ln in text.splitlines() if ln.startswith("| (") or ln.startswith("| Fig.")]
    assert len(table) >= 18
    names = {n for ln in table for n in re.findall(r"`((?:localizer|sessions)\.[\w.]+)`", ln)}
    assert len(names) >= 12
    for dotted in sorted(names):
        parts = dotted.split(".")
        for split in range(len(parts) - 1, 0, -1):  # the longest importable module prefix
            try:
                obj = importlib.import_module(".".join(parts[:split]))
            except ImportError:
                continue
            for attr in parts[split:]:
                assert hasattr(obj, attr), f"docs/algorithm.md names {dotted}, which does not exist"
                obj = getattr(obj, attr)
            break
        else:
            raise AssertionError(f"docs/algorithm.md names {dotted}: no such module")
