"""LearningConfig: the paper's defaults, TOML loading (top level or [learning]), bad keys."""

from __future__ import annotations

from pathlib import Path

import pytest

from assemblylearn.config import load_toml
from assemblylearn.errors import ConfigError
from assemblylearn.learning.config import LearningConfig, load_learning_config


def test_defaults_are_the_papers() -> None:
    cfg = LearningConfig()
    assert (cfg.n_subintervals, cfg.n_bins, cfg.codebook_size, cfg.n_states) == (32, 8, 16, 5)
    assert cfg.topology == "left-right" and cfg.selection == "hmm" and cfg.spline_rule == "gcv"
    assert cfg.n_iter >= 200 and cfg.tol_nats <= 1e-3  # hmmlearn's 10 / 1e-2 stop too early
    assert cfg.stay == pytest.approx(1 - 5 / 32)
    assert cfg.min_samples == 32 * 16


def test_learning_table_and_top_level(tmp_path: Path) -> None:
    tabled = tmp_path / "a.toml"
    tabled.write_text('[learning]\ncodebook_size = 12\nselection = "hmm+consistency"\n')
    cfg = load_toml(LearningConfig, tabled, table="learning")
    assert cfg.codebook_size == 12 and cfg.selection == "hmm+consistency"
    assert load_learning_config(tabled) == cfg
    flat = tmp_path / "b.toml"
    flat.write_text("n_states = 4\nspline_rule = 'fixed'\nspline_lam_s3 = 1e-5\n")
    cfg = load_learning_config(flat)
    assert (cfg.n_states, cfg.spline_rule, cfg.spline_lam_s3) == (4, "fixed", 1e-5)


@pytest.mark.parametrize(("text", "match"), [
    ("[learning]\ncodebok_size = 16\n", r"bad\.toml.*unknown key 'codebok_size'"),
    ("[learning]\ncodebook_size = 1\n", r"bad\.toml.*codebook_size must be >= 2"),
    ("[learning]\nselection = 'best'\n", r"bad\.toml.*'selection' must be one of"),
    ("[learning]\nn_bins = 8\nmin_segment_samples = 10\n", r"min_segment_samples must be >= .*15"),
    ("[learning]\nn_states = 40\n", r"n_states must be in \[2, n_subintervals = 32\]"),
    ("[learning]\nspline_rule = 'loess'\n", r"'spline_rule' must be one of"),
])
def test_bad_values_name_file_and_field(tmp_path: Path, text: str, match: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_learning_config(bad)


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such config file"):
        load_learning_config(tmp_path / "nope.toml")
