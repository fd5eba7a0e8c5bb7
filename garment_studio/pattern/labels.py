"""Canonical panel labels: one name per panel instance, whatever the source called it.

The table lives in ``resources/panel_names.json`` (documented in
``resources/README_panel_names.md``).  Each entry is a canonical label, a
description, the GarmentCode panel names that map to it and other accepted
spellings.  Every panel *instance* keeps its own label -- left and right, front
and back, each numbered panel of a many-panel skirt -- so a label is always one
connected piece of cloth, which the segmentation network, the PSG extraction and
the flattening all rely on.

The order of :func:`canonical_labels` is the class order of the segmentation
network: new labels are only ever appended before ``"other"``, never reordered.
"""

from __future__ import annotations

import json
import re
import warnings
from functools import lru_cache

from garment_studio.resources import RESOURCES

OTHER = "other"
TABLE_PATH = RESOURCES / "panel_names.json"


class UnknownPanelWarning(UserWarning):
    """A panel name that the canonical label table does not know; it was mapped to ``other``."""


def _key(name: str) -> str:
    # Case and separators vary between exporters ("Left-FTorso", "left ftorso").
    return re.sub(r"[\s\-.]+", "_", str(name).strip().lower())


@lru_cache(maxsize=1)
def _table() -> tuple[tuple[str, ...], dict[str, str], dict[str, str]]:
    data = json.loads(TABLE_PATH.read_text(encoding="utf-8"))
    order: list[str] = []
    lookup: dict[str, str] = {}
    descriptions: dict[str, str] = {}
    for i, entry in enumerate(data["labels"]):
        label = entry["label"]
        if label in descriptions:
            raise ValueError(f"{TABLE_PATH}: labels[{i}].label {label!r} appears twice")
        order.append(label)
        descriptions[label] = entry.get("description", "")
        for name in [label, *entry.get("garmentcode", ()), *entry.get("aliases", ())]:
            key = _key(name)
            if lookup.get(key, label) != label:
                raise ValueError(f"{TABLE_PATH}: name {name!r} maps to both {lookup[key]!r} and {label!r}")
            lookup[key] = label
    if OTHER not in descriptions:
        raise ValueError(f"{TABLE_PATH}: the table must contain the label {OTHER!r}")
    return tuple(order), lookup, descriptions


def canonical_labels() -> list[str]:
    """The full ordered list of canonical labels (``"other"`` included, last).

    The position of a label is its class index for the segmentation network.
    """
    return list(_table()[0])


def label_index(label: str) -> int:
    """Class index of a canonical label (or of any name, mapped first)."""
    return _table()[0].index(canonical_label(label))


def is_known(name: str) -> bool:
    """Whether ``name`` is in the table (as a canonical label, GarmentCode name or alias)."""
    return _key(name) in _table()[1]


def canonical_label(name: str, warn: bool = True) -> str:
    """The canonical label of a panel name.

    Parameters
    ----------
    name : str
        A panel name: GarmentCode's (``left_ftorso``), an alias, or a canonical label.
    warn : bool
        Warn with :class:`UnknownPanelWarning` when the name is unknown.

    Returns
    -------
    str
        The canonical label; ``"other"`` for an unknown name.
    """
    label = _table()[1].get(_key(name))
    if label is None:
        if warn:
            warnings.warn(
                f"panel name {name!r} is not in the canonical label table; treated as {OTHER!r}",
                UnknownPanelWarning,
                stacklevel=2,
            )
        return OTHER
    return label


def describe_label(label: str) -> str:
    """A pattern maker's description of a canonical label ("left half of the bodice front")."""
    return _table()[2].get(canonical_label(label, warn=False), "")


def display_name(label: str) -> str:
    """A label written for people: ``torso_front_left`` -> ``torso front left``."""
    return canonical_label(label, warn=False).replace("_", " ") if is_known(label) else str(label)


def canonical_names(names, warn: bool = True) -> tuple[str, ...]:
    """Map a garment's ``label_names`` to canonical labels, keeping instances distinct.

    Unknown names all map to ``"other"``; when two different source names map to
    the same canonical label (two unknown panels, say), the later ones get a
    ``#2``, ``#3`` suffix so every panel stays a separate piece.
    """
    out: list[str] = []
    seen: dict[str, int] = {}
    for name in names:
        label = canonical_label(name, warn=warn)
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label}#{seen[label]}")
    return tuple(out)


def mirror_label(label: str) -> str | None:
    """The label of the mirror-image panel (``torso_front_left`` -> ``torso_front_right``);
    None for a label that is neither left nor right."""
    parts = label.split("_")
    swap = {"left": "right", "right": "left"}
    if not any(p in swap for p in parts):
        return None
    return "_".join(swap.get(p, p) for p in parts)
