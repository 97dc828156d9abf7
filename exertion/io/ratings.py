"""Blind ratings of a pose set, as agreement and study read them.

Since blind mode keeps its keys apart (``annotations/poses/<set>/<annotator>.json``,
``store.keys_path``), a pose set's ratings are the files in that folder. Older
sessions kept them with the full keyings: an annotator whose keying in
``annotations/`` holds keys at half the poses or more and has no ratings file
is read as rating the set, as before. ``mixed_keyings`` finds the keyings
where blind keys went into a full keying (``exertion check`` names them).
"""

from __future__ import annotations

import numpy as np

from exertion.annotation import Annotation
from exertion.errors import InputError
from exertion.io.poses import load_pose_set, on_poses, pose_sets, raters
from exertion.io.store import current_keys

KEYED_SHARE = 0.5        # an older keying rates a pose set when it keys half its poses


def keyed_poses(annotation: Annotation, poses) -> int:
    """How many of ``poses`` have a key on some channel (the most on one)."""
    return max((int(np.sum(tr.find(poses) >= 0)) for tr in annotation.tracks.values()),
               default=0)


def rates(annotation: Annotation, poses) -> bool:
    return keyed_poses(annotation, poses) >= KEYED_SHARE * len(poses)


def pose_ratings(session, pose_set: str, fps: float | None = None) -> dict[str, Annotation]:
    """Annotator -> their ratings of ``pose_set``: the ratings files, then
    older keyings in ``annotations/`` that key its poses (read as they are)."""
    out = {n: current_keys(session, n, fps, pose_set=pose_set).annotation
           for n in raters(session, pose_set)}
    poses = load_pose_set(session, pose_set)
    for name in session.annotators():
        if name in out:
            continue
        ann = current_keys(session, name, fps).annotation
        if rates(ann, poses):
            out[name] = ann
    return dict(sorted(out.items()))


def rating_of(session, pose_set: str, annotator: str, fps: float | None = None) \
        -> Annotation | None:
    """One annotator's ratings of a pose set (or an older keying that holds
    them), None when they have none yet."""
    if annotator in raters(session, pose_set):
        return current_keys(session, annotator, fps, pose_set=pose_set).annotation
    if annotator in session.annotators():
        ann = current_keys(session, annotator, fps).annotation
        if rates(ann, load_pose_set(session, pose_set)):
            return ann
    return None


def mixed_keyings(session, keyings: dict[str, Annotation]) -> list[str]:
    """One line per full keying (``keyings``: annotator -> the keys of
    ``annotations/<annotator>.json``, as the caller read them) that also
    holds blind keys of a pose set (keys at most of its poses and keys
    between them): a session keyed blind before ratings were kept apart."""
    sets = {}
    for pose_set in pose_sets(session):
        try:
            sets[pose_set] = load_pose_set(session, pose_set)
        except InputError:
            continue
    lines = []
    for name, ann in keyings.items():
        times = np.concatenate([tr.times for tr in ann.tracks.values()]) if ann.tracks \
            else np.zeros(0)
        for pose_set, poses in sets.items():
            n = keyed_poses(ann, poses)
            if n < KEYED_SHARE * len(poses) or on_poses(times, poses).all():
                continue               # not keyed there, or a pose-only keying: as meant
            lines.append(f"annotations/{name}.json: a full keying that also holds keys at "
                         f"{n} of the {len(poses)} poses of {pose_set!r}, probably blind "
                         f"ratings keyed into it before they were kept apart; agree reads "
                         f"them as {name}'s ratings, and they are part of the full keying "
                         "(export)")
    return lines
