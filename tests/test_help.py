"""``--help`` of every subcommand: one formatter, each default printed once and the right way round."""

from __future__ import annotations

import argparse
import re

import pytest

from stereonav.cli.main import SUBCOMMANDS, HelpFormatter, build_parser


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _option_blocks(text: str) -> list[str]:
    """One whitespace-normalised block per option of a --help text."""
    body = text.split("options:", 1)[1]
    blocks = re.split(r"\n(?=  -)", body)
    return [" ".join(b.split()) for b in blocks if b.strip().startswith("-")]


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_each_default_is_printed_once_and_never_as_a_python_value(name):
    p = _subparsers()[name]
    assert p.formatter_class is HelpFormatter
    text = p.format_help()
    for block in _option_blocks(text):
        assert block.lower().count("(default") <= 1, block
        for bad in ("(default: None)", "(default: True)", "(default: False)", "(default: [])", "(default: ['"):
            assert bad not in block, block
    assert "DESIGN.md" not in text  # users have docs/, not the design brief


def test_defaults_that_say_something_are_shown():
    subs = _subparsers()
    collect = " ".join(subs["collect"].format_help().split())
    assert "(default: 2)" in collect  # --workers
    evaluate = " ".join(subs["eval"].format_help().split())
    assert "(default: novel)" in evaluate  # --scenes, a list, as typed
    assert "docs/conventions.md" in evaluate  # --collisions cites the project's own docs
    demo = " ".join(subs["demo"].format_help().split())
    assert "(default: stereonav_demo)" in demo


def test_flags_do_not_print_their_internal_value():
    blocks = {b.split()[0].rstrip(","): b for b in _option_blocks(_subparsers()["train"].format_help())}
    for flag in ("--no-modular", "--no-progress", "--resume"):
        assert "default" not in blocks[flag].lower(), blocks[flag]
    bench = _option_blocks(_subparsers()["bench"].format_help())
    assert all("(default" not in b for b in bench if b.startswith(("--sim", "--models"))), bench


def test_train_model_options_lists_the_method_s_config_fields_and_exits(capsys):
    from stereonav.cli.main import main

    with pytest.raises(SystemExit) as stop:  # no --data / --out needed, as for --help
        main(["train", "--method", "snn", "--model-options"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert "--method snn (SNNConfig" in text
    assert "disparity_loss_weight = 0.0  (float)" in text and "auxiliary loss on the cost volume" in text
    assert "guidance = 'none'" in text  # a field of the shared base config, with its docstring
    assert "camera =" not in text  # set from the dataset, not an option
    assert "the cpu preset with the ours recipe sets: extractor_blocks=[1, 4, 1, 1]" in text


def test_field_docs_read_each_field_s_docstring_through_the_bases():
    from dataclasses import dataclass, field

    from stereonav.configs.fields import field_docs

    @dataclass
    class Base:
        a: int = 1
        """The a."""
        b: list = field(default_factory=lambda: [2])

    @dataclass
    class Child(Base):
        c: str = "x"
        """The c,
        over two lines."""

    docs = {f.name: (f.default, f.doc) for f in field_docs(Child)}
    assert docs == {"a": (1, "The a."), "b": ([2], ""), "c": ("x", "The c,\nover two lines.")}
    with pytest.raises(TypeError):
        field_docs(int)
