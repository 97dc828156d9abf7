"""From a session to its proposal layer: track (once, resumable, here or on
a Dask cluster), measure, scale or calibrate, and make the layer.

``assist SESSION``, ``assist --study DIR`` and the annotator's refit all
go through here, so a layer is made the same way wherever it is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exertion.assist import store
from exertion.assist.landmarks import MODEL_NAME, MODEL_PACKAGE, FaceTrack, model_version
from exertion.errors import ExertionError
from exertion.io.video import VideoSource


@dataclass
class Job:
    """One session's video to track."""

    folder: Path
    video: Path
    key: dict
    width: int
    height: int

    @property
    def partial(self) -> store.Partial:
        return store.Partial(self.folder, self.key)

    @property
    def frames(self) -> int:
        return self.key["frames"]


def job_for(session) -> Job:
    if session.video is None:
        raise ExertionError(f"{session.folder}: session.toml has no [media] video to measure "
                            "the face in")
    with VideoSource(session.video, prefetch=False, cache_mb=16) as v:
        return Job(Path(session.folder), Path(v.path), store.video_key(v), v.info.width,
                   v.info.height)


def cached_track(job: Job) -> FaceTrack | None:
    t = store.read_track(job.folder, job.key)
    if t is not None and not (t.width and t.height):
        t.width, t.height = job.width, job.height
    return t


def track_chunk(video: str, start: int, stop: int) -> np.ndarray:
    """One chunk's points (what a Dask worker runs)."""
    from exertion.assist.landmarks import track_frames

    with VideoSource(video, prefetch=False, cache_mb=16) as v:
        return track_frames(v, start, stop)


def _here(tasks, progress):
    from exertion.assist.landmarks import track_frames

    for job, a, b in tasks:
        with VideoSource(job.video, prefetch=False, cache_mb=16) as v:
            yield job, a, track_frames(v, a, b, progress)


def _on_cluster(tasks, progress, scheduler):
    from distributed import as_completed

    from exertion.io.cluster import client_for, workers_of

    client = client_for(scheduler)
    try:
        workers_of(client, scheduler)
        with client.as_current():
            futures = {client.submit(track_chunk, str(job.video), a, b, pure=False):
                       (job, a, b) for job, a, b in tasks}
            for fut in as_completed(futures):
                job, a, b = futures[fut]
                yield job, a, fut.result()
                if progress is not None:
                    progress(b - a)
    finally:
        client.close()


def track_jobs(jobs: list[Job], progress=None, scheduler: str | None = None) -> None:
    """Track every chunk not yet on disk (``progress(n)`` per frame here,
    per chunk on a cluster), then merge each video's chunks into its track."""
    todo = [j for j in jobs if not store.has_track(j.folder, j.key)]
    tasks = [(j, a, b) for j in todo for a, b in j.partial.missing()]
    run = _here(tasks, progress) if scheduler is None else _on_cluster(tasks, progress,
                                                                        scheduler)
    for job, a, points in run:
        job.partial.save(a, points)
    for j in todo:
        points = j.partial.merged()
        if points is None:          # a chunk failed to save: said by the caller's check
            continue
        store.write_track(j.folder, j.key, FaceTrack(points, j.key["fps"], j.width, j.height))
        j.partial.clear()


def pending_frames(jobs: list[Job]) -> int:
    """Frames still to track over these jobs (for one progress bar)."""
    n = 0
    for j in jobs:
        if not store.has_track(j.folder, j.key):
            n += sum(b - a for a, b in j.partial.missing())
    return n


def provenance(video_name: str) -> dict:
    return {"model": MODEL_NAME, "model_package": f"{MODEL_PACKAGE} {model_version()}",
            "video": video_name, "command": "exertion assist"}


@dataclass
class Made:
    layer: object              # ProposalLayer
    proposals: object          # propose.Proposals
    calibration: object | None


def make_layer(session, track: FaceTrack, channels: list[str], name: str, settings,
               annotation=None, span=None, video_name: str | None = None) -> Made:
    """The layer for ``channels``: scaled per participant, or with
    ``annotation`` calibrated on its keys (those in ``span`` only, if given)."""
    from exertion.assist.calibrate import calibrate, features, propose_calibrated
    from exertion.assist.measures import measure
    from exertion.assist.propose import propose, to_layer, turned

    if not track.found.any():
        raise ExertionError(f"{session.video}: no face found in any of its {len(track.points)} "
                            "frames: nothing to propose (the face should be frontal and at "
                            "least ~100 px wide)")
    fm = measure(track, settings.max_turn_deg)
    prov = provenance(video_name or Path(session.video).name)
    by_id = {c.id: c for c in session.channels}
    cal = None
    if annotation is None:
        props = propose(fm, channels, session.exercises, settings)
        away = turned(fm)
        unsure = {c: away for c in props.values}
    else:
        feats = features(fm, settings)
        cal = calibrate(feats, fm.frame_rate, annotation, channels, span)
        props, unsure = propose_calibrated(feats, fm, cal, channels)
        prov["calibration"] = cal.to_dict(feats.names)
    layer = to_layer(props, name, by_id, fm.frame_rate, settings, prov, unsure)
    return Made(layer, props, cal)


def settings_of(layer):
    """The proposal settings a layer was made with (its provenance), or the defaults."""
    from dataclasses import fields

    from exertion.assist.propose import Settings

    given = (layer.provenance.get("settings") if layer is not None else None) or {}
    known = {f.name for f in fields(Settings)}
    try:
        return Settings(**{k: v for k, v in given.items() if k in known})
    except TypeError:
        return Settings()


def refit(session, annotation, settings):
    """(layer, path): ``annotation``'s calibrated layer ``assist-<annotator>``
    from the session's kept face track, written. What the annotator's Ctrl+R
    runs, in a child process."""
    from exertion.assist.propose import CHANNEL_MEASURES
    from exertion.io.proposal_file import write_layer

    job = job_for(session)
    track = cached_track(job)
    if track is None:
        raise ExertionError("no face track of this video yet: run exertion assist on the "
                            "session once (it measures the video; a refit then takes seconds)")
    name = f"assist-{annotation.annotator}"
    chans = [c.id for c in session.channels if c.id in CHANNEL_MEASURES]
    made = make_layer(session, track, chans, name, settings, annotation,
                      video_name=job.video.name)
    path = session.annotation_path(name)
    session.annotations_dir.mkdir(exist_ok=True)
    write_layer(path, made.layer)
    return made.layer, path
