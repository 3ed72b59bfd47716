"""Dotted ``--set SECTION.FIELD=VALUE`` overrides of a preset: one configuration path for every command."""

from __future__ import annotations

import pytest

from stereonav.configs import get_preset
from stereonav.configs.presets import apply_overrides


def test_overrides_change_the_named_fields_only():
    base = get_preset("cpu")
    p = apply_overrides(base, ["train.batch_size=64", "train.lr=1", 'data.camera={"hfov_deg": 70}',
                               "data.resolution=[168, 94]", "eval.max_steps=300"])
    assert p.train.batch_size == 64 and p.train.lr == 1.0 and isinstance(p.train.lr, float)
    assert p.data.camera_spec().hfov_deg == 70 and p.data.resolution == (168, 94)
    assert p.eval.max_steps == 300 and p.train.policy_epochs == base.train.policy_epochs
    assert apply_overrides(base, []) == base


@pytest.mark.parametrize("override, message", [
    ("train.batchsize=64", "train has no field 'batchsize'"),
    ("optim.lr=1", "unknown section 'optim'"),
    ("train.batch_size=large", "train.batch_size is a int"),
    ("batch_size=64", "SECTION.FIELD=VALUE"),
])
def test_a_bad_override_names_the_problem(override, message):
    with pytest.raises(ValueError, match=message):
        apply_overrides(get_preset("cpu"), [override])


def test_commands_refuse_a_bad_override_before_doing_anything(tmp_path, capsys):
    from stereonav.cli.main import main

    assert main(["eval", "--method", "expert", "--out", str(tmp_path / "e"), "--set", "eval.steps=3"]) == 2
    assert "eval has no field 'steps'" in capsys.readouterr().err
    assert not (tmp_path / "e").exists()
