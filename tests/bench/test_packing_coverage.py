"""The coverage bench's scoring and outputs (bench/packing_coverage.py), on hand-made cases."""

import numpy as np
import pytest

from bench.packing_coverage import centroid_markdown, centroid_scoring, cluster_centroid, markdown, outputs, summarise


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


# omega* at 1000 - 50j rad/s: a neighbour 20 rad/s up with half its residue is in its cluster; one as
# close holding 0.05 of it, one 60 rad/s away (beyond the half-width 50), an overdamped one and one
# below the main peak are not.
STAR, NEAR = 1000 - 50j, 1020 - 52j
POLES = np.array([300 - 10j, STAR, NEAR, 990 - 49j, 1060 - 55j, -700j])
RESIDUES = np.array([-3 + 0j, -2 + 0.4j, -1 + 0.3j, -0.1 + 0j, -1.5 + 0j, -4 + 0j])


def test_a_cluster_of_two_modes_has_their_residue_weighted_centre():
    centroid, modes = cluster_centroid(POLES, RESIDUES, STAR)
    a, b = RESIDUES[1], RESIDUES[2]
    assert modes == 2
    assert centroid == pytest.approx((a * STAR + b * NEAR) / (a + b), abs=1e-9)
    # Far from the pair its one pole matches their first two moments: the error falls as w^-3.
    w = np.array([1e5, 2e5])
    pair = a / (w - STAR) + b / (w - NEAR)
    one = (a + b) / (w - centroid)
    assert abs(pair[1] - one[1]) < abs(pair[0] - one[0]) / 7


def test_a_lone_mode_is_its_own_centroid():
    centroid, modes = cluster_centroid(POLES[[0, 1, 3, 4, 5]], RESIDUES[[0, 1, 3, 4, 5]], STAR)
    assert modes == 1 and centroid == pytest.approx(STAR, rel=1e-14)


def test_the_fits_are_rescored_against_the_centroid_by_stress():
    clusters = {(0, 3.2e6): (STAR, STAR + 30 - 40j, 2), (0, 44.8e3): (300 - 10j, 300 - 10j, 1)}
    # A fit on the centroid (30 std from p*) and one 0.5 std from a lone p*, with std 1 rad/s.
    results = [_case(0, 3.2e6, 1e-3, 30.0), _case(0, 44.8e3, 1e-3, 0.5)]
    results[0]["star"]["im_error"] = -40.0
    s = {"grains": 1000, "material": "tungsten", "stresses": [44.8e3, 3.2e6], "noise": [1e-3],
         "sets": {"test/default": {"results": results}}}
    s["centroid"] = centroid_scoring(s, clusters, "python -m bench.packing_coverage --grains 1000 --rescore")
    t = s["centroid"]["sets"]["test/default"]
    assert t["all"]["exact"]["within_3"] == pytest.approx(2 / 4)
    assert t["all"]["centroid"]["within_1"] == pytest.approx(1.0)
    assert t["all"]["multi_mode"] == pytest.approx(0.5)
    high = t["by_stress"]["3200000.0"]
    assert high["spread_median"] == pytest.approx(50 / np.sqrt(2))
    assert (high["misses"], high["clustered_misses"], high["clustered_misses_within_3"]) == (1, 1, 1)
    assert high["clustered_error_left_median"] == pytest.approx(0.0, abs=1e-9)
    text = centroid_markdown(s)
    assert "`python -m bench.packing_coverage --grains 1000 --rescore`" in text
    assert "| test | default | 3200 kPa | 1 | 1.00 | 35.36 | 35.4 | 0.00 / 0.00 / 0.00 |" in text


def test_a_run_of_other_variants_has_its_own_section_and_json():
    assert outputs(1000, "hidden") == ("coverage-1000-hidden", "packing_coverage_1000_hidden.json")
    assert outputs(100, "hidden") == ("coverage-100-hidden", "packing_coverage_100_hidden.json")
