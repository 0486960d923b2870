"""A hand's model files as element trees: read, written, and reordered (SDF and URDF).

The plant reads a model through Drake's parser; what changes a model before the parser
sees it (the fingers' joints into the description's order here, the plant errors in
:func:`cybhand_drake.models.perturbed_models`) edits a copy of its file through these.
The model's own files are never written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

from cybhand_drake.errors import ModelError
from cybhand_drake.hands import HandDescription

__all__ = ["read_model", "write_model", "joint_ends", "chain_joints", "described_order", "anchor_files"]


# Element trees of SDF text: the drake: tags carry no namespace declaration, so they are
# renamed on reading and back on writing.
def read_model(path: Path) -> ET.Element:
    """The element tree of an SDF, URDF or MJCF file (its ``drake:`` tags renamed ``drake__``).

    Raises:
        ModelError: the file is not well-formed XML.
    """
    text = path.read_text().replace("<drake:", "<drake__").replace("</drake:", "</drake__")
    try:
        return ET.fromstring(text)
    except ET.ParseError as err:
        raise ModelError(f"cannot read model {path}: {err}") from None


def write_model(element: ET.Element, path: Path) -> None:
    """Write an element tree of :func:`read_model` back as a model file (its ``drake:`` tags restored)."""
    text = ET.tostring(element, encoding="unicode").replace("<drake__", "<drake:").replace("</drake__", "</drake:")
    path.write_text('<?xml version="1.0"?>\n' + text)


def joint_ends(joint: ET.Element) -> tuple[str | None, str | None]:
    """(parent, child) link names of an SDF joint (``<parent>NAME``) or a URDF one (``<parent link="NAME"/>``); None where it has none."""
    ends = [joint.find(tag) for tag in ("parent", "child")]
    return tuple(None if e is None else (e.get("link") or (e.text or "").strip()) for e in ends)


def chain_joints(model: ET.Element, hand: HandDescription, finger) -> list[ET.Element]:
    """The joints of a finger's chain in a one-file SDF or a URDF, palm to tip (fixed ones included)."""
    joints = {child: j for j in model.iter("joint") for child in [joint_ends(j)[1]] if child is not None}
    chain, name = [], finger.tip
    while name != hand.palm_link:
        if name not in joints or len(chain) > len(joints):
            raise ModelError(f"{hand.path}: link-length errors cannot follow finger {finger.name!r} from {finger.tip!r} to the palm in {hand.model.name}")
        chain.append(joints[name])
        name = joint_ends(joints[name])[0]
    return chain[::-1]


@contextlib.contextmanager
def described_order(hand: HandDescription) -> Iterator[HandDescription]:
    """The hand with its model listing the fingers' joints in the description's order of fingers.

    The plant numbers the joints in the order the model lists them, and every stacked
    vector follows the description's order of fingers. Where a one-file model lists
    them otherwise, the hand is a temporary copy of its folder whose model has each
    finger's chain of joints moved, finger by finger, to the end of the model (the
    model's own file is not changed); a model that is already in order, or whose
    fingers are included models, is the hand itself.

    Yields:
        the description of the hand, or of the reordered copy.
    """
    root = read_model(hand.model)
    parent = root if hand.model.suffix == ".urdf" else root.find("model")
    if parent is None or list(root.iter("include")):
        yield hand
        return
    try:
        chains = [[j for j in chain_joints(parent, hand, finger) if j.get("type") != "fixed"] for finger in hand.fingers]
    except ModelError:  # a chain that cannot be followed: the plant's own check says which (finger_chains)
        yield hand
        return
    elements = list(parent)
    firsts = [elements.index(chain[0]) if chain and chain[0] in elements else -1 for chain in chains]
    if firsts == sorted(firsts) or min(firsts) < 0:
        yield hand
        return
    for chain in chains:
        for joint in chain:
            parent.remove(joint)
            parent.append(joint)
    anchor_files(root, hand.model.parent)
    with tempfile.TemporaryDirectory(prefix="cybhand-order-") as tmp:
        ordered = dataclasses.replace(hand, model=Path(tmp) / hand.model.name)  # its packages stay the hand's own folders
        write_model(root, ordered.model)
        yield ordered


def anchor_files(root: ET.Element, folder: Path) -> None:
    """Make a model's relative file references (SDF ``<uri>``, URDF ``filename``) absolute, as seen from ``folder``.

    A copy of the model written elsewhere then still draws the meshes of the original,
    which outlive the copy (the plant keeps their names, and a viewer opens them later).
    """
    for element in root.iter():
        if element.tag == "uri" and element.text and "://" not in element.text and not Path(element.text.strip()).is_absolute():
            element.text = (folder / element.text.strip()).resolve().as_uri()
        name = element.get("filename")
        if name and "://" not in name and not Path(name).is_absolute():
            element.set("filename", str((folder / name).resolve()))
