#!/usr/bin/env python3
"""Stone Soup's GNN tracker on boresight's plane measurements (`boresight bench fusion`).

The outside comparison of docs/accuracy.md ("Outside comparison: Stone Soup's GNN"):
the very measurements boresight's tracker fuses (the same plots, the same corrections,
placed in the system plane with the same covariances by boresight's measurement model) go
through a standard Stone Soup tracker built from its own components:

- motion: CombinedLinearGaussianTransitionModel of two ConstantVelocity models
  (state [x, vx, y, vy], white-acceleration PSD `accel_psd_m2_per_s3`);
- KalmanPredictor / KalmanUpdater, each detection with its own LinearGaussian
  measurement model (mapping (0, 2), noise covariance = boresight's R_xy);
- DistanceHypothesiser with the Mahalanobis measure, missed distance = the gate
  (sqrt of the chi-square quantile of boresight's gate probability, 2 dof);
- GNNWith2DAssignment;
- M-of-N initiation: MultiMeasurementInitiator (a holding track is started by every
  detection no track took; it is confirmed once it has `min_points` updates, and dropped
  when it goes `holding_time_s` without one);
- deletion of confirmed tracks that go `delete_time_s` without an update.

One detection per tracker step, in the order given (global measurement-time order), as
boresight's in-process replay hands its tracker one plot per batch.

Two changes to how Stone Soup's classes run, neither changing a result: a track that is
not associated keeps its last update (Stone Soup's tracker loop and its
MultiMeasurementInitiator append the prediction; for a linear Gaussian constant-velocity
model predicting from the last update is the same as predicting through the appended
predictions), and the deleters compare the time of that last update (UpdateTimeDeleter
scans every state of a track on every step: with one detection per step both made the
cost grow with the square of the run's length, and the memory with plots x tracks).

Input (JSON lines): a header {"format": "boresight-plane-measurements/1", "tracker": {...}},
then one measurement per line {"i", "t_ns", "x", "y", "r": [xx, xy, yy]}.
Output (JSON lines): one event per track update {"track", "status", "i", "t_ns", "x", "y",
"vx", "vy", "p": upper triangle of the (x, y, vx, vy) covariance}, statuses "tentative"
(the holding track's updates, written when it is confirmed), "confirmed", "deleted" ("i"
the last measurement); the last line {"summary": {...}} with the wall time of the tracking
loop alone (perf_counter; building the detections and writing excluded).

Usage: stonesoup_gnn.py IN.jsonl OUT.jsonl
"""

import json
import sys
import time
from datetime import datetime, timedelta

import numpy as np
import stonesoup
from stonesoup.base import Property
from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
from stonesoup.deleter.base import Deleter
from stonesoup.hypothesiser.distance import DistanceHypothesiser
from stonesoup.initiator.simple import MultiMeasurementInitiator
from stonesoup.measures import Mahalanobis
from stonesoup.models.measurement.linear import LinearGaussian
from stonesoup.models.transition.linear import (
    CombinedLinearGaussianTransitionModel,
    ConstantVelocity,
)
from stonesoup.predictor.kalman import KalmanPredictor
from stonesoup.types.detection import Detection
from stonesoup.types.state import GaussianState
from stonesoup.updater.kalman import KalmanUpdater

FORMAT = "boresight-plane-measurements/1"
EPOCH = datetime(2000, 1, 1)


def fail(msg):
    sys.stderr.write(f"stonesoup_gnn.py: {msg}\n")
    sys.exit(2)


def read_input(path):
    with open(path, encoding="utf-8") as f:
        header = json.loads(f.readline())
        if header.get("format") != FORMAT:
            fail(f"{path}: not a {FORMAT} file (header {header!r})")
        rows = [json.loads(line) for line in f if line.strip()]
    return header, rows


class LastUpdateTimeDeleter(Deleter):
    """UpdateTimeDeleter for tracks that hold updates only: deleted once the last update
    is more than `time_since_update` before `timestamp`."""

    time_since_update: timedelta = Property(doc="Maximum time since the last update")

    def check_for_deletion(self, track, timestamp=None, **kwargs):
        return timestamp - track.state.timestamp > self.time_since_update


class HoldingInitiator(MultiMeasurementInitiator):
    """MultiMeasurementInitiator.initiate, with a missed holding track keeping its last
    update instead of appending the prediction, and the deleter given the step's time."""

    def initiate(self, detections, timestamp, **kwargs):
        sure_tracks = set()
        associated = set()
        if self.holding_tracks:
            associations = self.data_associator.associate(self.holding_tracks, detections, timestamp)
            for track, hypothesis in associations.items():
                if hypothesis:
                    track.append(self.updater.update(hypothesis))
                    associated.add(hypothesis.measurement)
                if len(track) >= self.min_points:
                    sure_tracks.add(track)
                    self.holding_tracks.remove(track)
            self.holding_tracks -= self.deleter.delete_tracks(self.holding_tracks, timestamp=timestamp)
        self.holding_tracks |= self.initiator.initiate(detections - associated, timestamp)
        return sure_tracks


def build_tracker(cfg):
    q = float(cfg["accel_psd_m2_per_s3"])
    transition = CombinedLinearGaussianTransitionModel(
        [ConstantVelocity(q), ConstantVelocity(q)]
    )
    predictor = KalmanPredictor(transition)
    updater = KalmanUpdater(measurement_model=None)
    hypothesiser = DistanceHypothesiser(
        predictor, updater, measure=Mahalanobis(), missed_distance=float(cfg["gate_mahalanobis"])
    )
    associator = GNNWith2DAssignment(hypothesiser)
    sv = float(cfg["initial_velocity_sigma_mps"])
    prior = GaussianState(
        np.zeros((4, 1)),
        np.diag([0.0, sv * sv, 0.0, sv * sv]),
        timestamp=EPOCH,
    )
    initiator = HoldingInitiator(
        prior_state=prior,
        deleter=LastUpdateTimeDeleter(time_since_update=timedelta(seconds=float(cfg["holding_time_s"]))),
        data_associator=associator,
        updater=updater,
        min_points=int(cfg["min_points"]),
    )
    deleter = LastUpdateTimeDeleter(time_since_update=timedelta(seconds=float(cfg["delete_time_s"])))
    return associator, updater, initiator, deleter


def detections_of(rows):
    """Detections in input order; each knows its row by `metadata['i']`."""
    t0 = rows[0]["t_ns"] if rows else 0
    out = []
    for row in rows:
        xx, xy, yy = row["r"]
        model = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.array([[xx, xy], [xy, yy]]))
        ts = EPOCH + timedelta(microseconds=(row["t_ns"] - t0) / 1000.0)
        out.append(
            Detection(
                np.array([[row["x"]], [row["y"]]]),
                timestamp=ts,
                measurement_model=model,
                metadata={"i": row["i"]},
            )
        )
    return t0, out


def upper(p):
    # Stone Soup's state is [x, vx, y, vy]; boresight's (x, y, vx, vy).
    order = [0, 2, 1, 3]
    m = p[np.ix_(order, order)]
    return [float(m[a, b]) for a in range(4) for b in range(a, 4)]


def main():
    if len(sys.argv) != 3:
        fail("usage: stonesoup_gnn.py IN.jsonl OUT.jsonl")
    header, rows = read_input(sys.argv[1])
    cfg = header["tracker"]
    associator, updater, initiator, deleter = build_tracker(cfg)
    t0, detections = detections_of(rows)
    ids = {}  # track -> our id
    events = []  # (track id, status, row index, state)

    def track_id(track):
        if track not in ids:
            ids[track] = len(ids) + 1
        return ids[track]

    tracks = set()
    started = time.perf_counter()
    for det in detections:
        now = det.timestamp
        step = {det}
        associations = associator.associate(tracks, step, now)
        unassociated = set(step)
        for track, hyp in associations.items():
            if hyp:
                track.append(updater.update(hyp))
                unassociated.discard(hyp.measurement)
                events.append((track_id(track), "confirmed", hyp.measurement.metadata["i"], track.state))
        gone = deleter.delete_tracks(tracks, timestamp=now)
        for track in gone:
            last = track.state.hypothesis.measurement.metadata["i"]
            events.append((track_id(track), "deleted", last, None, now))
        tracks -= gone
        for track in initiator.initiate(unassociated, now):
            updates = list(track)
            tid = track_id(track)
            for s in updates[:-1]:
                events.append((tid, "tentative", s.hypothesis.measurement.metadata["i"], s))
            events.append((tid, "confirmed", updates[-1].hypothesis.measurement.metadata["i"], updates[-1]))
            tracks.add(track)
    loop_wall_s = time.perf_counter() - started

    by_i = {row["i"]: row for row in rows}
    with open(sys.argv[2], "w", encoding="utf-8") as out:
        for ev in events:
            tid, status, i = ev[0], ev[1], ev[2]
            if status == "deleted":
                t_ns = t0 + round((ev[4] - EPOCH).total_seconds() * 1e9)
                out.write(json.dumps({"track": tid, "status": status, "i": i, "t_ns": t_ns}) + "\n")
                continue
            s = ev[3]
            x = s.state_vector
            out.write(
                json.dumps(
                    {
                        "track": tid,
                        "status": status,
                        "i": i,
                        "t_ns": by_i[i]["t_ns"],
                        "x": float(x[0, 0]),
                        "y": float(x[2, 0]),
                        "vx": float(x[1, 0]),
                        "vy": float(x[3, 0]),
                        "p": upper(np.asarray(s.covar)),
                    }
                )
                + "\n"
            )
        out.write(
            json.dumps(
                {
                    "summary": {
                        "plots": len(detections),
                        "loop_wall_s": loop_wall_s,
                        "tracks_confirmed": len(ids),
                        "stonesoup_version": stonesoup.__version__,
                        "numpy_version": np.__version__,
                    }
                }
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
