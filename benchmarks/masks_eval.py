"""External instance masks on the OSD learn split: do the patches follow the masks, and does the
belief put the parts of one object back together?

Each learn frame's raw part labels (``_label_raw.png``: the parts of every object marked apart)
are given to ``perceive`` as masks, so patches = parts; the belief (500 samples, seed 0) then
groups them. Prints, over all frames: patches, patches inside exactly one part, same-object patch
pairs joined in the most likely composition, different-object pairs joined, and multi-part objects
recovered exactly (all their patches one object, nothing else with them). Only the learn split is
read (the test frames are for evaluation). docs/architecture.md ("a segmenter") has the figures.

    .venv/bin/python benchmarks/masks_eval.py [--every K]     # every K-th learn frame (default 1)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from objcomp_replay.belief import MCMCParams, estimate_belief  # noqa: E402
from objcomp_replay.perception import perceive  # noqa: E402
from objcomp_replay.sources.osd import load_osd_frame, load_osd_parts, osd_frame_names  # noqa: E402

OSD_LEARN = Path(os.environ.get("OBJCOMP_SHARED_DATA", ROOT.parent / "shared" / "data")) / "osd-learn"


def _majority(values: np.ndarray) -> int:
    vals, counts = np.unique(values, return_counts=True)
    return int(vals[np.argmax(counts)])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=1, help="use every K-th learn frame")
    args = ap.parse_args()
    t = dict(frames=0, patches=0, one_part=0, same=0, same_joined=0, diff=0, diff_joined=0,
             multi_part=0, exact=0)
    for name in osd_frame_names(OSD_LEARN)[::args.every]:
        frame, objects = load_osd_frame(OSD_LEARN, name)
        parts = load_osd_parts(OSD_LEARN, name)
        t0 = time.perf_counter()
        pc = perceive(frame.rgb, frame.depth, frame.K, masks=parts)
        belief = estimate_belief(pc, [], seed=0, params=MCMCParams(n_samples=500))
        labels = pc.patch_labels
        obj = np.array([_majority(objects[labels == i]) for i in range(pc.n_patches)])
        t["one_part"] += sum(len(np.unique(parts[labels == i])) == 1 for i in range(pc.n_patches))
        comp = belief.labels[belief.most_likely()] if belief.labels.shape[0] else np.zeros(0, int)
        for i in range(pc.n_patches):
            for j in range(i + 1, pc.n_patches):
                if obj[i] < 2 or obj[j] < 2:  # table (1) or unlabelled (0)
                    continue
                key = "same" if obj[i] == obj[j] else "diff"
                t[key] += 1
                t[f"{key}_joined"] += int(comp[i] == comp[j])
        for o in set(obj.tolist()) - {0, 1}:
            idx = np.flatnonzero(obj == o)
            if len(idx) > 1:
                t["multi_part"] += 1
                t["exact"] += int(len(set(comp[idx].tolist())) == 1
                                  and int(np.sum(comp == comp[idx[0]])) == len(idx))
        t["frames"] += 1
        t["patches"] += pc.n_patches
        print(f"{name:8s} {pc.n_patches:3d} patches  {time.perf_counter() - t0:.1f} s", flush=True)
    print(t)
    print(f"patches inside one part {t['one_part']}/{t['patches']}; same-object pairs joined "
          f"{t['same_joined']}/{t['same']} ({t['same_joined'] / max(t['same'], 1):.3f}); "
          f"different-object pairs joined {t['diff_joined']}/{t['diff']} "
          f"({t['diff_joined'] / max(t['diff'], 1):.3f}); multi-part objects exact "
          f"{t['exact']}/{t['multi_part']}")


if __name__ == "__main__":
    main()
