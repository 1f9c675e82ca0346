"""A section's by_size settings apply unless the command line sets the key."""

from omegaconf import OmegaConf

from pipelines.size_settings import sized_section


def _cfg(size: str):
    return OmegaConf.create({"size": size, "navigation": {
        "conditions": ["a", "b"], "episodes": 4, "limits": {"time_s": 100.0, "actions": 700},
        "by_size": {"smoke": {"conditions": ["a"], "episodes": 1, "limits": {"time_s": 20.0}, "extra": True}}}})


def test_the_size_settings_go_on_top_of_the_section():
    nc = sized_section(_cfg("smoke"), "navigation", cli_keys=[])
    assert list(nc.conditions) == ["a"] and nc.episodes == 1 and nc.extra
    assert nc.limits.time_s == 20.0 and nc.limits.actions == 700      # merged, not replaced
    assert list(sized_section(_cfg("default"), "navigation", cli_keys=[]).conditions) == ["a", "b"]   # no settings for the size


def test_keys_set_on_the_command_line_win_over_the_size_settings():
    cfg = _cfg("smoke")
    cfg.navigation.conditions = ["c"]          # as Hydra composes navigation.conditions=[c]
    cfg.navigation.limits.time_s = 5.0
    nc = sized_section(cfg, "navigation", cli_keys=["conditions", "limits.time_s"])
    assert list(nc.conditions) == ["c"] and nc.limits.time_s == 5.0
    assert nc.episodes == 1                    # the size's value where the command line is silent


def test_outside_a_hydra_job_no_key_counts_as_given():
    from pipelines.size_settings import command_line_keys

    assert command_line_keys("navigation") == []
