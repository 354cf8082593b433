"""The documentation in the repository: links resolve, nothing points outside it, and every command
and option of the command line is documented."""

import re
from pathlib import Path

import typer.main

from viaopt.cli import app

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_docs_links_resolve_inside_the_repository():
    assert len(DOCS) >= 6
    seen = 0
    for doc in DOCS:
        for target in LINK.findall(doc.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+://", target):
                continue
            p = (doc.parent / target).resolve()
            assert p.exists(), f"{doc.name}: broken link {target}"
            assert ROOT in p.parents or p == ROOT, f"{doc.name}: {target} points outside the repository"
            seen += 1
    assert seen >= 6


def test_every_command_and_option_is_documented():
    text = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")
    group = typer.main.get_command(app)
    assert len(group.commands) >= 10
    for name, cmd in group.commands.items():
        assert f"## viaopt {name}" in text, f"command {name} has no section in docs/commands.md"
        section = text.split(f"## viaopt {name}", 1)[1].split("\n## ", 1)[0]
        for param in cmd.params:
            for opt in param.opts:
                if opt.startswith("--") and opt not in ("--help",):
                    assert opt in section, f"{name} {opt} is not documented in its section"


def test_every_robot_file_range_is_documented():
    from viaopt.robot.model import SANE

    text = (ROOT / "docs" / "robot-file.md").read_text(encoding="utf-8").split("## Accepted ranges", 1)[1]
    for key, (_, hi, _unit) in SANE.items():
        row = next((ln for ln in text.splitlines() if ln.startswith(f"| `{key}` |")), None)
        assert row is not None, f"docs/robot-file.md: no accepted-range row for {key}"
        assert f"to {hi:g}" in row, (key, row)
