"""The README's interface table is generated from ros_nodes.contract: regenerate it when the contract changes."""

from __future__ import annotations

from pathlib import Path

from ros_nodes.contract import markdown_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_holds_the_generated_interface_table():
    assert markdown_table() in README.read_text(), (
        "README.md's interface table differs from ros_nodes.contract; paste the output of "
        "`python -c 'from ros_nodes.contract import markdown_table; print(markdown_table())'`")
