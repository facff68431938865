"""Regenerate ``v20/ferry.py`` from ``ferry.xml`` with pymavlink's own mavgen.

Run ``python -m ferry_dialect.generate``; ``tests/test_dialect.py`` checks that the committed
module equals a fresh generation, so the XML and the code never drift apart.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
XML = HERE / "ferry.xml"
OUT = HERE / "v20" / "ferry.py"


def generate(out_path: Path = OUT, xml_path: Path = XML) -> Path:
    """Generate the MAVLink 2 Python module for ``xml_path`` (ferry.xml) into ``out_path``."""
    import pymavlink
    from pymavlink.generator import mavgen

    defs = Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory() as tmp:
        # mavgen resolves <include> relative to the XML: lay common.xml and its includes beside it.
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(defs / name, Path(tmp) / name)
        xml = Path(tmp) / "ferry.xml"
        shutil.copy(xml_path, xml)
        opts = mavgen.Opts(
            str(Path(tmp) / "ferry"), wire_protocol="2.0", language="Python3", validate=False
        )
        mavgen.mavgen(opts, [str(xml)])
        out_path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(tmp) / "ferry.py", out_path)
    return out_path


if __name__ == "__main__":
    print(generate(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT))
