"""report.md (and report.html with the pictures inline) from a reproduce run folder.

Every figure is read from the files the stages wrote, so the report says nothing that the run
folder cannot show.
"""

from __future__ import annotations

import base64
import json
import math
from collections import Counter
from pathlib import Path

from markdown_it import MarkdownIt

from deeptrack_cli.configs.train import default_preset
from deeptrack_cli.configs.world import stored_world
from deeptrack_cli.files import write_text
from deeptrack_cli.provenance import DISTRIBUTION
from deeptrack_cli.reproduce.pipeline import STAGES_FILE, Paths
from deeptrack_cli.train.table1 import PAPER_MEAN, PAPER_TABLE1, mean_and_std

SECTIONS = ("Setup", "Dataset", "Table 1: cross-validation", "Errors", "Training curves", "Closed loop",
            "Time and memory")
FOLLOW_SECTION = "Continuous following"
WORLDS_SECTION = "Harder worlds"
CLASS_SETS_SECTION = "Velocity class sets"
CLASS_SETS_DIR = "class_sets"  # where `benchmarks/class_sets.py --out RUN/class_sets` leaves its figures


def _table(head: list[str], rows: list[list]) -> list[str]:
    lines = ["| " + " | ".join(str(h) for h in head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _fmt(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def setup_section(root: Path) -> list[str]:
    config = json.loads((root / "config.json").read_text())
    prov = json.loads((root / "provenance.json").read_text())
    collect, sim = config["collect"], config["collect"]["sim"]
    cam = sim["camera"]
    preset = config["train"]["preset"] or default_preset(config["train"]["data"])
    lines = ["## Setup", "",
             f"- Robots: two TurtleBot-2 (Kobuki base, wheel radius {sim['robot']['wheel_radius']} m, "
             f"separation {sim['robot']['wheel_separation']} m, acceleration limit {sim['robot']['max_wheel_accel']} "
             "m/s^2), PyBullet wheel velocity control.",
             f"- Camera: {cam['width']}x{cam['height']}, {cam['hfov_deg']} degrees horizontal view, "
             f"{cam['mount_z']} m high, {-cam['mount_x']} m behind the base centre.",
             f"- Positions: {collect['positions']} placements from forward {collect['forward_m']} m x lateral "
             f"{collect['lateral_m']} m; {collect['pairs']} pairs; step {collect['step_seconds']} s; "
             f"sampling '{collect['sampling']}'; seed {collect['seed']}.",
             f"- Network preset '{preset}', {config['folds']} folds (split seed "
             f"{config['split_seed']}), training seed {config['train']['seed']}.",
             f"- deeptrack {prov['deeptrack_version']} at commit {prov['git_commit']}; "
             + ", ".join(f"{k} {v}" for k, v in prov["packages"].items() if k not in ("deeptrack", DISTRIBUTION)) + ".",
             f"- Machine: {prov['machine']['processor']}, {prov['machine']['cpu_count']} CPUs, "
             f"{prov['machine']['platform']}.", ""]
    lines += ["Velocity classes:", ""]
    lines += _table(["class", "v (m/s)", "w (rad/s)"], [[k, v, w] for k, (v, w) in enumerate(collect["classes"])])
    return lines


def dataset_section(root: Path) -> list[str]:
    summary = json.loads((root / "dataset.json").read_text())
    lines = ["## Dataset", "", f"{summary['pairs']} pairs at {summary['positions']} positions, "
             f"{summary['image_size'][0]}x{summary['image_size'][1]}; the target is visible in I2 in "
             f"{100 * summary['visible_fraction']:.2f} % of pairs; fingerprint `{summary['fingerprint']}`.", ""]
    lines += _table(["class", *range(len(summary["histogram"]))], [["pairs", *summary["histogram"]]])
    lines += ["Sample pairs per class (I1 left, I2 right):", "", "![gallery](gallery.png)", ""]
    return lines


def cv_section(root: Path) -> list[str]:
    paths = Paths(root)
    cv = json.loads((paths.cv / "cv.json").read_text())
    k = len(cv["accuracy_per_fold"])
    head = ["", *[str(i + 1) for i in range(k)], "mean", "std"]
    single_view = cv.get("single_view_accuracy_per_fold")
    if single_view:  # scored with test-time mirror averaging; the single view's row below it
        rows = [_fold_row("this run, mirror-averaged", cv["accuracy_per_fold"]),
                _fold_row("this run, single view", single_view)]
    else:
        rows = [_fold_row("this run", cv["accuracy_per_fold"])]
    baseline_file = paths.baseline / "baseline.json"
    baseline = json.loads(baseline_file.read_text()) if baseline_file.is_file() else None
    if baseline:
        rows.append(_fold_row("baseline (no learning)", baseline["accuracy_per_fold"]))
    std = (sum((a - PAPER_MEAN) ** 2 for a in PAPER_TABLE1) / (len(PAPER_TABLE1) - 1)) ** 0.5
    paper_folds = PAPER_TABLE1 if k == len(PAPER_TABLE1) else [""] * k  # per fold only where both have 5
    rows.append(["paper (5 folds)", *paper_folds, PAPER_MEAN, _fmt(std)])
    averaged = ("; mirror-averaged: each pair's answer averaged with the answer to its mirrored pair, "
                "mirrored back" if single_view else "")
    lines = ["## Table 1: cross-validation", "",
             "Accuracy of each fold's model (trained on the other folds, last epoch) on the positions of the "
             f"held-out fold{averaged}; the baseline reads the target's velocity from its detections in both "
             "frames, nothing learned, on the same folds:", ""]
    lines += _table(head, rows)
    if "v_rmse_per_fold" in cv:
        rmse = [_fold_row("this run, v (m/s)", cv["v_rmse_per_fold"]), _fold_row("this run, w (rad/s)",
                                                                                  cv["w_rmse_per_fold"])]
        if baseline:
            rmse += [_fold_row("baseline, v (m/s)", [f["v_rmse"] for f in baseline["per_fold"]]),
                     _fold_row("baseline, w (rad/s)", [f["w_rmse"] for f in baseline["per_fold"]])]
        lines += ["RMSE of the answered velocity against the commanded one:", "", *_table(head, rmse)]
    lines += ["![answered against commanded velocity](cv/velocity_scatter.png)", ""] \
        if (paths.cv / "velocity_scatter.png").is_file() else []
    lines += _table(["class", "support", "precision", "recall", "F1"],
                    [[r["class"], r["support"], _fmt(r["precision"]), _fmt(r["recall"]), _fmt(r["f1"])]
                     for r in cv["overall"]["per_class"]])
    return lines


def _fold_row(label: str, values: list[float]) -> list:
    mean, std = mean_and_std(values)
    return [label, *[_fmt(a) for a in values], _fmt(mean), _fmt(std)]


def class_set_table(payload: dict) -> list[str]:
    """The comparison of class tables, classification against regression, one row per table and method."""
    head = ["classes", "method", "accuracy (mean +- std)", "single view", "v RMSE (m/s)", "w RMSE (rad/s)",
            f"{payload['folds']} folds (min)"]
    rows = []
    for row in payload["rows"]:
        for method in ("classification", "regression"):
            figures = row[method]
            single = figures.get("single_view_accuracy_per_fold")
            rows.append([f"{row['classes']} (`{row['table']}`)", method,
                         f"{_fmt(figures['accuracy_mean'])} +- {_fmt(figures['accuracy_std'])}",
                         _fmt(mean_and_std(single)[0]) if single else "", _fmt(figures["v_rmse"]),
                         _fmt(figures["w_rmse"]), f"{figures['seconds'] / 60:.1f}"])
    return _table(head, rows)


def class_sets_section(root: Path) -> list[str]:
    """The class-set comparison, where `benchmarks/class_sets.py` was run into the run folder."""
    folder = root / CLASS_SETS_DIR
    if not (folder / "class_sets.json").is_file():
        return []
    payload = json.loads((folder / "class_sets.json").read_text())
    lines = [f"## {CLASS_SETS_SECTION}", "",
             f"The dataset relabelled for each class table from its stored velocities; {payload['folds']}-fold "
             f"cross-validation of the class head, preset '{payload['preset']}', split seed "
             f"{payload.get('split_seed', 0)}. The regression (the velocity head alone) never sees a label, so one "
             "cross-validation serves every table: its answer is scored by its nearest class. Accuracy is "
             "mirror-averaged where a single-view figure stands beside it; RMSE is of the answered velocity (a "
             "class's, or the regression's) against the commanded one. "
             f"`benchmarks/class_sets.py`, commit {payload['provenance']['git_commit']}.", ""]
    lines += class_set_table(payload)
    if (folder / "class_sets.png").is_file():
        lines += [f"![accuracy and RMSE against the number of classes]({CLASS_SETS_DIR}/class_sets.png)", ""]
    return lines


def errors_section(root: Path) -> list[str]:
    return ["## Errors", "", "Confusion matrix, all folds' held-out pairs:", "", "![confusion](cv/confusion.png)", "",
            "Misclassified held-out pairs with the sent, true and predicted velocity (the paper's Figure 11):", "",
            "![misclassified](cv/misclassified.png)", ""]


def curves_section(root: Path) -> list[str]:
    if (root / "final" / "curves.png").is_file():
        lines = ["## Training curves", "", "The final model, trained on every position:", "",
                 "![final](final/curves.png)", ""]
    else:
        lines = ["## Training curves", "", "The closed loop drives the folds' networks answering as one (each "
                 "trained without its held-out positions, together on all of them):", ""]
    for fold in sorted(Paths(root).cv.glob("fold_*/curves.png")):
        lines += [f"![{fold.parent.name}]({fold.relative_to(root).as_posix()})"]
    return lines + [""]


def track_section(root: Path) -> list[str]:
    lines = ["## Closed loop", "", "Every policy on the same seeded episodes (mean +- standard deviation over "
             "episodes); steps tracked before the target was lost, success = never lost.", ""]
    for folder in sorted(root.glob("track_*")):
        payload = json.loads((folder / "track.json").read_text())
        cfg = payload["config"]
        lines += [f"### Scenario '{cfg['scenario']}': {cfg['episodes']} episodes of up to {cfg['steps']} steps", ""]
        rows = []
        for name, s in payload["summary"].items():
            t = payload["timing"][name]
            rows.append([name, _fmt(s["success"]["mean"], 2),
                         f"{_fmt(s['steps_tracked']['mean'], 1)} +- {_fmt(s['steps_tracked']['std'], 1)}",
                         f"{_fmt(s['distance_error_m']['mean'])} +- {_fmt(s['distance_error_m']['std'])}",
                         f"{_fmt(s['bearing_error_deg']['mean'], 2)} +- {_fmt(s['bearing_error_deg']['std'], 2)}",
                         f"{_fmt(s['reward']['mean'], 1)} +- {_fmt(s['reward']['std'], 1)}",
                         _fmt(s["step_accuracy"]["mean"]), f"{1000 * t['seconds_per_step']:.0f}",
                         f"{t['network_ms_per_step']:.1f}"])
        lines += _table(["policy", "success", "steps tracked", "distance error m", "bearing error deg", "reward",
                         "step accuracy", "ms/step", "network ms/step"], rows)
        lines += [f"![trajectories]({folder.name}/trajectories.png)", ""]
    return lines


def follow_section(root: Path) -> list[str]:
    """The learned follower: its data, its DAgger rounds, every policy per scenario, a strip of its view."""
    if not (root / "follow_dataset.json").is_file():
        return []
    data = json.loads((root / "follow_dataset.json").read_text())
    lines = [f"## {FOLLOW_SECTION}", "",
             f"Both robots move at once; the follower sees and acts at {data['camera_hz']} Hz. Dataset: "
             f"{data['episodes']} episodes, {data['frames']} frames ({data['seconds']:.0f} s), "
             f"{data['image_size'][0]}x{data['image_size'][1]}, the follower driven by the perturbed expert; "
             f"fingerprint `{data['fingerprint']}`.", ""]
    dagger = json.loads((root / "dagger" / "dagger.json").read_text())
    lines += ["DAgger rounds (each round's follower on the evaluation seed, never a reported one):", ""]
    lines += _table(["round", "episodes", "success", "time tracked s", "distance error m", "bearing error deg"],
                    [[r["round"], r["episodes"], _fmt(r["success"], 2), _fmt(r["time_tracked_s"], 1),
                      _fmt(r["distance_error_m"]), _fmt(r["bearing_error_deg"], 2)] for r in dagger["rounds"]])
    lines += [f"Round {dagger['best']} is the follower below.", ""]
    for folder in sorted(root.glob("follow_*")):
        if not (folder / "track.json").is_file():
            continue
        payload = json.loads((folder / "track.json").read_text())
        cfg = payload["config"]
        lines += [f"### Scenario '{cfg['scenario']}': {cfg['episodes']} episodes of {cfg['seconds']:g} s", ""]
        rows = [[name, _fmt(s["success"]["mean"], 2), f"{_fmt(s['time_tracked_s']['mean'], 1)}",
                 f"{_fmt(s['distance_error_m']['mean'])} +- {_fmt(s['distance_error_m']['std'])}",
                 f"{_fmt(s['bearing_error_deg']['mean'], 2)} +- {_fmt(s['bearing_error_deg']['std'], 2)}",
                 _fmt(s["reward"]["mean"], 1), _fmt(s["collision"]["mean"], 2), _fmt(s["invisible_frames"]["mean"], 1)]
                for name, s in payload["summary"].items()]
        lines += _table(["policy", "success", "time tracked s", "distance error m", "bearing error deg", "reward",
                         "collisions", "frames unseen"], rows)
        lines += [f"![trajectories]({folder.name}/trajectories.png)", "", f"![errors]({folder.name}/errors.png)", ""]
        strip = video_strip(folder / "video_follower.mp4", folder / "follower_strip.png")
        if strip:
            lines += ["The follower's view in episode 0, what it read and what it sent:", "",
                      f"![strip]({folder.name}/{strip.name})", ""]
    return lines


def worlds_section(root: Path) -> list[str]:
    """The follower in the harder worlds: a table per world with the field's figures, a strip of its view."""
    folders = [folder for folder in sorted(root.glob("world_*")) if (folder / "track.json").is_file()]
    if not folders:
        return []
    lines = [f"## {WORLDS_SECTION}", "",
             "The follower of the section above in rooms drawn per episode with obstacles (`single`), two "
             "other-coloured robots crossing its view (`distracted`) or two look-alikes of the target "
             "(`ambiguous`); rooms from the track stream, which no collection draws (docs/worlds.md). "
             "Tracking rate: the share of ticks with the target's own pixels in view and its distance in the "
             "band; mislead: a distractor followed for longer than the lost time.", ""]
    for folder in folders:
        payload = json.loads((folder / "track.json").read_text())
        cfg = payload["config"]
        lines += [f"### World '{stored_world(cfg).world}': {cfg['episodes']} episodes of {cfg['seconds']:g} s", ""]
        rows = []
        for name, s in payload["summary"].items():
            lost = Counter(row["lost_reason"] for row in payload["episodes"][name] if row["lost_reason"])
            rows.append([name, _fmt(s["success"]["mean"], 2), _fmt(s["tracking_rate"]["mean"], 2),
                         _fmt(s["mislead"]["mean"], 2), _fmt(s["collision"]["mean"], 2),
                         f"{_fmt(s['distance_error_m']['mean'])} +- {_fmt(s['distance_error_m']['std'])}",
                         ", ".join(f"{count} {reason}" for reason, count in sorted(lost.items())) or "-"])
        lines += _table(["policy", "success", "tracking rate", "mislead", "collisions", "distance error m", "lost"],
                        rows)
        strip = video_strip(folder / "video_follower.mp4", folder / "follower_strip.png")
        if strip:
            lines += [f"![strip]({folder.name}/{strip.name})", ""]
    return lines


def video_strip(video: Path, out: Path, frames: int = 4) -> Path | None:
    """``frames`` evenly spaced frames of ``video`` side by side as one PNG (None without the video)."""
    import cv2
    import numpy as np

    if not video.is_file():
        return None
    capture = cv2.VideoCapture(str(video))
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    picks, images = set(np.linspace(0, max(count - 1, 0), frames).astype(int).tolist()), []
    for k in range(count):
        ok, image = capture.read()
        if not ok:
            break
        if k in picks:
            images.append(image)
    capture.release()
    if not images:
        return None
    cv2.imwrite(str(out), np.hstack(images))
    return out


def timing_section(root: Path) -> list[str]:
    """Seconds and memory per stage, with the commit that ran it: a resumed run may span several."""
    stages = json.loads((root / STAGES_FILE).read_text())
    rows = [[name, f"{entry['seconds']:.0f}", f"{entry['peak_memory_mb']:.0f}", (entry.get("git_commit") or "")[:7]]
            for name, entry in stages.items()]
    total = sum(entry["seconds"] for entry in stages.values())
    return ["## Time and memory", ""] + _table(["stage", "seconds", "peak memory MB (all processes)", "commit"],
                                               rows + [["total", f"{total:.0f}", "", ""]])


def header_section(root: Path) -> list[str]:
    """The title and the run folder, named by its own name: the report lives in it, and an absolute
    path would name the machine that made it rather than the folder a reader has."""
    return ["# Deep-Track reproduction report", "",
            f"Run folder `{Path(root).resolve().name}` (the folder of this report). Every figure below is read "
            "from the files beside this report.", ""]


def write_report(root: Path) -> Path:
    root = Path(root)
    lines = header_section(root)
    for section in (setup_section, dataset_section, cv_section, errors_section, curves_section, class_sets_section,
                    track_section, follow_section, worlds_section, timing_section):
        lines += section(root)
    text = "\n".join(lines)
    write_text(root / "report.md", text)
    write_text(root / "report.html", markdown_to_html(text, root))
    return root / "report.md"


STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:2px 8px}img{max-width:100%}")


def markdown_to_html(text: str, root: Path) -> str:
    """The report as one HTML page (markdown-it-py, tables on), its pictures inlined as data URIs."""
    renderer = MarkdownIt("commonmark").enable("table")
    tokens = renderer.parse(text)
    for token in tokens:
        for child in token.children or []:
            if child.type == "image":
                source = root / child.attrGet("src")
                if source.is_file():
                    child.attrSet("src", "data:image/png;base64," + base64.b64encode(source.read_bytes()).decode())
    body = renderer.renderer.render(tokens, renderer.options, {})
    return (f"<!doctype html><meta charset='utf-8'><title>Deep-Track reproduction</title><style>{STYLE}</style>\n"
            + body)
