"""How the built-in templates in ``resources/templates/`` are made from GarmentCode exemplars.

Each built-in is a real pattern from ``../shared/data/garmentcode-specs/`` (120
designs that are *not* in the draped corpus, so the corpus measures the
automatic choice on garments the templates never saw), cut down to the panels
of its garment type: seams to the panels left out become open edges (a dress's
bodice without its skirt is a top with an open hem).  Panels that designs of the
type may lack are marked optional.

Regenerate with ``python -m garment_studio.pattern.builtins [SPECS_DIR]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

TORSO = ["left_ftorso", "right_ftorso", "left_btorso", "right_btorso"]
SLEEVES = ["left_sleeve_f", "left_sleeve_b", "right_sleeve_f", "right_sleeve_b"]
SLEEVE_CUFFS = ["sl_left_cuff_f", "sl_left_cuff_b", "sl_right_cuff_f", "sl_right_cuff_b"]
SLEEVE_CUFF_SKIRTS = ["sl_left_cuff_skirt_f", "sl_left_cuff_skirt_b", "sl_right_cuff_skirt_f", "sl_right_cuff_skirt_b"]
COLLAR = ["left_collar_front", "left_collar_back", "right_collar_front", "right_collar_back"]
WAISTBAND = ["wb_front", "wb_back"]
SKIRT2 = ["skirt_front", "skirt_back"]
PANTS = ["pant_f_l", "pant_f_r", "pant_b_l", "pant_b_r"]
PANT_CUFFS = ["pant_l_cuff_f", "pant_l_cuff_b", "pant_r_cuff_f", "pant_r_cuff_b"]
PANT_FLARES = ["pant_l_cuff_skirt_f", "pant_l_cuff_skirt_b", "pant_r_cuff_skirt_f", "pant_r_cuff_skirt_b"]

# name: (exemplar spec, garment type, panels kept, optional panels, description)
RECIPES: dict[str, tuple[str, str, list[str] | None, list[str], str]] = {
    "tshirt": ("spec_0071", "top", TORSO + SLEEVES, [], "T-shirt: front and back halves, set-in sleeves"),
    "shirt": (
        "spec_0083",
        "top",
        TORSO + SLEEVES + SLEEVE_CUFFS + COLLAR,
        SLEEVE_CUFFS + COLLAR,
        "shirt with sleeves; cuffs and collar optional",
    ),
    "shirt_flared_cuffs": (
        "spec_0057",
        "top",
        TORSO + SLEEVES + SLEEVE_CUFFS + SLEEVE_CUFF_SKIRTS + COLLAR,
        SLEEVE_CUFFS + SLEEVE_CUFF_SKIRTS + COLLAR,
        "shirt with flared cuffs; cuffs, their flares and collar optional",
    ),
    "sleeveless_top": ("spec_0003", "top", None, [], "sleeveless top: front and back halves"),
    "hooded_top": ("spec_0116", "top", None, [], "sleeveless hooded top"),
    "collared_top": ("spec_0023", "top", None, [], "sleeveless top with a collar"),
    "dress": ("spec_0010", "dress", None, [], "dress: bodice sewn straight to a two-panel skirt"),
    "dress_waistband": ("spec_0008", "dress", None, [], "dress: bodice, waistband, two-panel skirt"),
    "dress_godets": (
        "spec_0056",
        "dress",
        None,
        ["ins_skirt_front_2", "ins_skirt_back_2"],
        "dress: bodice, waistband, skirt with godets",
    ),
    "skirt_2_panels": ("spec_0054", "skirt", None, [], "skirt: front and back panels with waistband"),
    "skirt_4_panels": (
        "spec_0163",
        "skirt",
        SKIRT2 + ["skirt_front_0", "skirt_back_0"] + WAISTBAND,
        [],
        "skirt of four panels (two tiers of front and back) with waistband",
    ),
    "skirt_many_panels": (
        "spec_0185",
        "skirt",
        None,
        [f"skirt_panel_{i}" for i in range(6, 15)],
        "many-panel (gored) skirt with waistband; panels beyond six optional",
    ),
    "skirt_tiers": (
        "spec_0032",
        "skirt",
        None,
        [f"skirt_{fb}_{i}" for fb in ("front", "back") for i in range(1, 5)],
        "tiered skirt with waistband; tiers beyond the second optional",
    ),
    "skirt_godets": (
        "spec_0086",
        "skirt",
        None,
        [f"ins_skirt_{fb}_{i}" for fb in ("front", "back") for i in range(2, 4)],
        "skirt with godets and waistband; godets beyond two a side optional",
    ),
    "dress_many_panels": (
        "spec_0046",
        "dress",
        None,
        [f"skirt_panel_{i}" for i in range(5, 7)],
        "dress: bodice, waistband, many-panel skirt; panels beyond five optional",
    ),
    "pants": (
        "spec_0159",
        "pants",
        PANTS + PANT_CUFFS + WAISTBAND,
        PANT_CUFFS,
        "trousers with waistband; cuffs optional",
    ),
    "pants_flared_cuffs": (
        "spec_0110",
        "pants",
        None,
        [],
        "trousers with waistband and flared cuffs",
    ),
    "pants_cuffs_flares": (
        "spec_0168",
        "pants",
        PANTS + PANT_CUFFS + PANT_FLARES,
        [],
        "trousers with waistband, cuffs and flares below them",
    ),
    "jumpsuit": ("spec_0062", "jumpsuit", None, [], "sleeveless jumpsuit: bodice sewn to trousers"),
}


# name: (donor spec, its panels grafted on where it sews them, segment names matching).
# The specifications' only trousers with cuffs and flares below them are a jumpsuit's
# (spec_0168): its legs take spec_0159's waistband, whose trousers are cut the same
# (the same leg edges sewn to the waist).
GRAFTS: dict[str, tuple[str, list[str]]] = {"pants_cuffs_flares": ("spec_0159", WAISTBAND)}


def default_specs_root() -> Path:
    from garment_studio.mesh.corpus import default_corpus_root

    return default_corpus_root().parent / "garmentcode-specs"


def build_builtin(name: str, specs_root=None):
    """The built-in template ``name`` rebuilt from its exemplar specification."""
    from garment_studio.pattern.from_spec import template_from_spec
    from garment_studio.pattern.labels import canonical_label
    from garment_studio.pattern.template import graft

    spec, gtype, keep, optional, description = RECIPES[name]
    root = Path(specs_root) if specs_root is not None else default_specs_root()
    template = template_from_spec(
        root / f"{spec}_specification.json",
        name=name,
        garment_type=gtype,
        keep=keep,
        optional=optional,
        description=f"{description} (from GarmentCode {spec})",
    )
    if name not in GRAFTS:
        return template
    donor_spec, grafted = GRAFTS[name]
    donor = template_from_spec(root / f"{donor_spec}_specification.json", keep=list(keep) + grafted)
    return graft(
        template,
        donor,
        [canonical_label(p, warn=False) for p in grafted],
        description=f"{description} (from GarmentCode {spec}, the {', '.join(grafted)} of {donor_spec})",
    )


def main(argv=None) -> int:
    from garment_studio.resources import TEMPLATES

    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]) if argv else default_specs_root()
    TEMPLATES.mkdir(parents=True, exist_ok=True)
    for name in RECIPES:
        t = build_builtin(name, root)
        t.save(TEMPLATES / f"{name}.json")
        print(f"{name}: {len(t.panels)} panels, {len(t.seams)} seams, {len(t.darts)} darts")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
