"""``effmass import``: a legacy ``f_hz,M1_kg,M2_kg`` text spectrum as a run file."""

from __future__ import annotations

from effmass.analysis.textio import read_spectrum_text
from effmass.app.commands.common import writable_new_file
from effmass.app.storage.sample import Sample
from effmass.app.text_import import import_text


def run(args) -> int:
    out = writable_new_file(args.out)
    sample = None
    if args.static_mass_kg is not None:
        spectrum = read_spectrum_text(args.input)
        material = str(spectrum.metadata.get("material", "unknown"))
        sample = Sample(material=material, static_mass_kg=args.static_mass_kg)
    path = import_text(args.input, out, stress_pa=args.stress_pa, sample=sample)
    print(f"{args.input} -> {path}")
    return 0
