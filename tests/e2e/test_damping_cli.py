"""``effmass analyze --damping`` and ``--hidden-modes``: what the stated std assumes of the
sample, from the command line."""

from __future__ import annotations

import json

import pytest

from effmass.app.campaign import Campaign
from effmass.app.storage.truth import read_truth
from tests.e2e.cli import effmass
from tests.e2e.test_bad_input import refused


def _analysis(capsys, tmp_path, campaign, damping, *flags):
    out = tmp_path / f"{damping}{''.join(flags)}.json"
    code, _, _ = effmass(capsys, "analyze", campaign, "--damping", damping, *flags, "--json", out)
    assert code == 0
    return json.loads(out.read_text())


def test_proportional_damping_changes_the_std_of_a_packing_and_is_recorded(tmp_path, capsys,
                                                                         packing_demo_campaign):
    # N = 100: the main peak holds several comparable modes (docs/bench/packing.md), the case
    # the option is for; at N = 20 omega* has no rival and both models give the same std.
    campaign = packing_demo_campaign
    free, proportional = (_analysis(capsys, tmp_path, campaign, d) for d in ("free", "proportional"))
    assert free["damping_model"] == "free" and proportional["damping_model"] == "proportional"
    assert free["hidden_modes"] is proportional["hidden_modes"] is False
    assert free["version"] == proportional["version"] == 2
    runs = sorted(campaign.glob("run_*.h5"))
    assert [r["source"] for r in free["runs"]] == [r["source"] for r in proportional["runs"]] == \
        [str(run) for run in runs]
    for run, a, b in zip(runs, free["runs"], proportional["runs"]):
        star_a, star_b = a["omega_star"], b["omega_star"]
        # The option states the error differently; the fitted poles are the same.
        assert (star_a["re"], star_a["im"]) == (star_b["re"], star_b["im"])
        assert [(p["re"], p["im"]) for p in a["poles"]] == [(p["re"], p["im"]) for p in b["poles"]]
        # Rivals at the peak: 'free' spans the distance to the farthest, 'proportional' the rms
        # distance over omega* and every comparable pole (a cluster's mode may lie anywhere
        # among them) and the width beyond the damping parabola: wider or narrower, not equal.
        assert star_b["re_std"] != pytest.approx(star_a["re_std"], rel=0.05)
        assert any("other pole(s) at the main peak" in note for note in b["notes"])
        # Checked against the simulator's omega*: within 3 of the std stated for a packing
        # (0.98 of the held-out packing fits are, docs/bench/packing.md).
        truth = read_truth(run)["omega_star"]
        assert abs(star_b["re"] - truth.real) < 3 * star_b["re_std"]
        assert abs(star_b["im"] - truth.imag) < 3 * star_b["im_std"]
    # 'effmass figures --damping' analyses the campaign through this entry point.
    assert Campaign.open(campaign).analysis({"proportional_damping": True}).damping_model == "proportional"


@pytest.mark.parametrize("damping", ["free", "proportional"])
def test_hidden_modes_add_the_resolution_floor_to_a_packing_and_are_recorded(tmp_path, capsys, packing_demo_campaign,
                                                                            damping):
    campaign = packing_demo_campaign
    plain = _analysis(capsys, tmp_path, campaign, damping)
    hidden = _analysis(capsys, tmp_path, campaign, damping, "--hidden-modes")
    assert plain["hidden_modes"] is False and hidden["hidden_modes"] is True
    assert plain["damping_model"] == hidden["damping_model"] == damping and hidden["version"] == 2
    runs = sorted(campaign.glob("run_*.h5"))
    assert [r["source"] for r in hidden["runs"]] == [str(run) for run in runs]
    for run, a, b in zip(runs, plain["runs"], hidden["runs"]):
        assert b["noise_sigma_kg"] == a["noise_sigma_kg"]
        assert len(a["poles"]) == len(b["poles"])
        for pa, pb in zip(a["poles"], b["poles"]):
            # Same poles and residues; each pole's variance gains (|Im p|)^2 sigma |Im p| / |A|.
            assert [pa[k] for k in ("re", "im", "residue_re", "residue_im")] == \
                [pb[k] for k in ("re", "im", "residue_re", "residue_im")]
            gamma = abs(pa["im"])
            floor2 = gamma**2 * a["noise_sigma_kg"] * gamma / abs(complex(pa["residue_re"], pa["residue_im"]))
            assert pb["re_std"] ** 2 - pa["re_std"] ** 2 == pytest.approx(floor2, rel=1e-6)
            assert pb["im_std"] ** 2 - pa["im_std"] ** 2 == pytest.approx(floor2, rel=1e-6)
        star_a, star_b = a["omega_star"], b["omega_star"]
        assert (star_a["re"], star_a["im"]) == (star_b["re"], star_b["im"])
        assert star_b["re_std"] > star_a["re_std"] and star_b["im_std"] > star_a["im_std"]
        assert any(n.startswith("resolution floor for hidden modes: ") for n in b["notes"])
        assert not any("resolution floor" in n for n in a["notes"])
        truth = read_truth(run)["omega_star"]
        assert abs(star_b["re"] - truth.real) < 3 * star_b["re_std"]
        assert abs(star_b["im"] - truth.imag) < 3 * star_b["im_std"]
    # 'effmass figures --hidden-modes' analyses the campaign through this entry point.
    assert Campaign.open(campaign).analysis({"hidden_modes": True}).hidden_modes is True


@pytest.mark.parametrize("argv, words", [
    (["--damping", "viscous"], ["invalid choice: 'viscous'", "'proportional'"]),
    (["--damping", "proportional", "--method", "reference"], ["--damping proportional", "--method default"]),
    (["--hidden-modes", "--method", "reference"], ["--hidden-modes is an option of --method default"]),
])
def test_a_bad_damping_is_refused_in_one_line(tmp_path, capsys, argv, words):
    text = tmp_path / "x.csv"
    text.write_text("# stress_pa: 1e5\n# static_mass_kg: 0.1\nf_hz,M1_kg,M2_kg\n100,0.1,0.0\n")
    refused(capsys, ["analyze", str(text), *argv], {}, words)
