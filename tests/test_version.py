"""The release is written once, in pyproject.toml; the installed distribution is where every command, the
package and the vehicle's AUTOPILOT_VERSION read it."""

from __future__ import annotations

import argparse
import re
import tomllib
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import pytest

import quadsitl
from firmware_model.host.process import build_parser as fw_parser
from groundstation.shell import build_parser as gcs_parser
from mavdialect.wire import VERSION, version_word
from quadsitl.cli import build_parser as quadsitl_parser
from sim.process import build_parser as sim_parser
from tests import ROOT


def test_the_version_is_pyproject_s_and_written_nowhere_else() -> None:
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert VERSION == metadata.version("quadsitl") == declared == quadsitl.__version__
    # no second copy of the number in the code or the citation (CHANGELOG.md names releases, as it must)
    assert not any(line.startswith("version:") for line in (ROOT / "CITATION.cff").read_text().splitlines())
    as_text = r"""["']""" + re.escape(declared) + r"""["']"""  # "0.1.0"
    as_tuple = r"\(\s*" + r",\s*".join(declared.split(".")) + r"\s*\)"  # (0, 1, 0)
    code = [p for p in ROOT.rglob("*.py") if ".git" not in p.parts and p.name != "quadsitl.py"
            and p != Path(__file__).resolve()]
    copies = [str(p.relative_to(ROOT)) for p in code if re.search(f"{as_text}|{as_tuple}", p.read_text())]
    assert copies == []


@pytest.mark.parametrize("prog,parser", [("quadsitl", quadsitl_parser), ("quadsitl-sim", sim_parser),
                                         ("quadsitl-fw", fw_parser), ("quadsitl-gcs", gcs_parser)])
def test_every_command_says_its_version(prog: str, parser: Callable[[], argparse.ArgumentParser],
                                        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        parser().parse_args(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"{prog} {VERSION}"


def test_autopilot_version_packs_major_minor_patch_and_official() -> None:
    assert version_word("1.2.3") == 0x010203FF
    assert version_word("0.1.0") == 0x000100FF
    assert version_word("2.0.0.dev4+g1234") == 0x020000FF  # a development build: its release's numbers
