"""Refitting the proposals to the annotator's keys so far (Ctrl+R).

The face track is the session's (``exertion assist`` measured it once);
the fit is ``assist --calibrate``'s, on a copy of this annotator's keys as
they are now, in a child process (in a thread of this one, its numpy and
scikit-learn work held the interpreter lock the UI thread needs: the
window's 10 ms timer stalled up to 62 ms). The layer it makes
(``assist-<name>``) replaces the one shown and is written to the session
folder.
"""

from __future__ import annotations

from dataclasses import fields

from exertion.annotator.workers import TaskWorker


def _settings(layer):
    from exertion.assist.propose import Settings

    given = (layer.provenance.get("settings") if layer is not None else None) or {}
    known = {f.name for f in fields(Settings)}
    try:
        return Settings(**{k: v for k, v in given.items() if k in known})
    except TypeError:
        return Settings()


def refit(session, annotation, settings):
    """(layer, path): the calibrated layer, written (runs on the worker)."""
    from exertion.assist.pipeline import cached_track, job_for, make_layer
    from exertion.assist.propose import CHANNEL_MEASURES
    from exertion.errors import ExertionError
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


class ProposalRefit:
    """The window's refit: one at a time, said in the status bar."""

    def __init__(self, window):
        self.w = window
        self.worker = TaskWorker("refit")
        self._pool = None            # the child process, started on the first refit
        self.worker.done.connect(self._done)
        self.worker.failed.connect(lambda m: self.w.show_banner(f"refit: {m}"))

    def start(self) -> str:
        w = self.w
        snapshot = w.store.annotation.copy()
        settings = _settings(w.proposals)
        if not self.worker.run(lambda: self._child().submit(refit, w.session, snapshot,
                                                            settings).result()):
            return "a refit is running already"
        n = snapshot.key_count
        return f"refitting the proposals to your {n} keys…"

    def _done(self, result):
        layer, path = result
        self.w.set_proposals(layer, path)
        cal = layer.provenance.get("calibration", {})
        errs = [f["rmse_cv"] for f in cal.get("channels", {}).values()
                if f.get("rmse_cv") is not None]
        self.w.say(f"proposals refitted to {cal.get('annotator', 'your')}'s keys"
                   + (f": held-out error {min(errs):.2f}-{max(errs):.2f}" if errs else ""), 8000)
        for note in cal.get("notes", [])[:2]:
            self.w.show_banner(f"refit: {note}")

    def _child(self):
        """One process for refits, kept for the next (runs on the worker thread)."""
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def stop(self):
        self.worker.stop()
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
