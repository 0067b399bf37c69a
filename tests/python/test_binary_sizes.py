"""The sizes of the shipped FMU binaries that fmu-build/README.md states, checked against
the built FMUs (so the README cannot go stale: a size change of more than 0.05 MB fails
here, and the table is updated from the message).

The table sits between the markers ``<!-- begin binary-sizes -->`` and
``<!-- end binary-sizes -->``; one row per binary of each FMU:
``| `fmu path` | `binary path in the FMU` | size in MB |``; every binary of every FMU
has its row.
"""

from __future__ import annotations

import re
import zipfile

from conftest import FMU_DIR

ROW = re.compile(
    r"^\| `(?P<fmu>[^`]+\.fmu)` \| `(?P<so>binaries/[^`]+\.(?:so|dll|dylib))` \| (?P<mb>\d+\.\d) \|$"
)
FMUS = [
    "target/fmu/UdeSmcController.fmu",
    "target/fmu/FlexibleJoint.fmu",
    "target/fmu/fmi3/UdeSmcController.fmu",
    "target/fmu/fmi3/FlexibleJoint.fmu",
]


def readme_sizes(repo) -> dict[tuple[str, str], float]:
    text = (repo / "fmu-build" / "README.md").read_text()
    block = text.split("<!-- begin binary-sizes -->")[1].split("<!-- end binary-sizes -->")[0]
    rows = {}
    for line in block.splitlines():
        m = ROW.match(line.strip())
        if m:
            rows[(m["fmu"], m["so"])] = float(m["mb"])
    return rows


def test_readme_binary_sizes_are_the_built_ones(repo):
    rows = readme_sizes(repo)
    # every binary of both FMUs, FMI 2.0 and 3.0, has a row, and no row is extra
    shipped = set()
    for fmu in FMUS:
        with zipfile.ZipFile(FMU_DIR / fmu.removeprefix("target/fmu/")) as z:
            shipped |= {(fmu, n) for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")}
    assert set(rows) == shipped, (sorted(shipped - set(rows)), sorted(set(rows) - shipped))
    wrong = []
    for (fmu, so), mb in rows.items():
        path = FMU_DIR / fmu.removeprefix("target/fmu/")
        with zipfile.ZipFile(path) as z:
            size = z.getinfo(so).file_size
        measured = round(size / 1e6, 1)
        print(f"{fmu} {so}: {size} bytes = {size / 1e6:.3f} MB")
        if measured != mb:
            wrong.append(f"{fmu} {so}: README {mb} MB, built {size} bytes ({measured} MB)")
    assert not wrong, "update fmu-build/README.md's binary-sizes table: " + "; ".join(wrong)
