"""The coverage bench's scoring and outputs (bench/packing_coverage.py), on hand-made cases."""

import pytest

from bench.packing_coverage import markdown, outputs, summarise


def _case(seed, stress, noise, re_error, std=1.0):
    star = {"re_error": re_error, "im_error": 0.0, "re_std": std, "im_std": std}
    return {"seed": seed, "stress_pa": stress, "noise_rel": noise, "noise_seed": 0, "star": star,
            "star_identified": True, "crb_star": None, "crb_star_alone": None, "secondary": [star]}


def test_each_size_has_its_own_section_and_file():
    assert outputs(100) == ("coverage", "packing_coverage.json")
    assert outputs(1000) == ("coverage-1000", "packing_coverage_1000.json")


def test_a_set_is_scored_strictly_by_stress_and_lists_its_misses():
    results = [_case(0, 44.8e3, 1e-3, 0.5), _case(0, 3.2e6, 1e-3, 5.0), _case(1, 3.2e6, 1e-3, 2.5),
               {"seed": 1, "stress_pa": 44.8e3, "noise_rel": 1e-3, "noise_seed": 0, "error": "no resonance"}]
    t = summarise(results, results, [], {"set": "test", "variant": "default", "seeds": [0, 1], "noise_seeds": [0]})
    # Re and Im pooled over the fits; the refused fit counts as two errors beyond any std.
    assert t["all"]["star"]["within_1"] == pytest.approx(4 / 8)
    assert t["all"]["star"]["within_3"] == pytest.approx(5 / 8)
    low, high = t["by_stress"]["44800.0"]["star"], t["by_stress"]["3200000.0"]["star"]
    assert low["within_1"] == pytest.approx(2 / 4) and low["misses"] == 1
    assert high["within_2"] == pytest.approx(2 / 4) and high["within_3"] == pytest.approx(3 / 4)
    assert [m[:2] for m in t["star_misses"]] == [[0, 3.2e6]]
    s = {"grains": 1000, "material": "tungsten", "stresses": [44.8e3, 3.2e6], "noise": [1e-3], "elapsed_s": 1.0,
         "command": "python -m bench.packing_coverage --grains 1000", "sets": {"test/default": t}}
    text = markdown(s)
    assert text.startswith("## Coverage of the stated std on packing ensembles (Dask), N = 1000")
    assert "`python -m bench.packing_coverage --grains 1000`" in text
    assert "| test | default | 3200 kPa | star | 2 |" in text
    assert "omega* beyond 3 std in 1 fits" in text
