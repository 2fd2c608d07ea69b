#!/usr/bin/env python3
"""Train a small two-level dense descriptor network for DensePE (thesis Sec. 4.3.3) and export
it to ONNX for `vloc-local-reconstruct --dense-model NET.onnx --dense-layers coarse,fine`.

InLoc matches VGG16 conv4 -> conv3 features of an ImageNet network coarse to fine. No weights
can be downloaded on vloc's machines, so this trains a network of the same shape (a coarse map
of large receptive field, a fine map of stride 4) on a training set of the user's: the RGB
images of a dataset's mapping part (kapture: <dataset>/mapping/sensors/records_data), e.g. a
vloc-synth building of another seed than the one evaluated (bench/localize/indoor_learned.sh).

Two kinds of pairs:
  homography  an image and the same image under a random homography (scale 0.7 to 1.8,
              rotation, perspective: what a query at another distance and angle sees of a wall)
              and a photometric change (gain, gamma, colour, blur, noise: another light);
  3D          with --pairs-3d: a query photo of the training set and a database image that sees
              its reference points (<dataset>/ground_truth/query_points.txt: query pixels with
              their world points), each point projected into the database camera and kept where
              the database depth agrees (not occluded): another viewpoint, light and furniture.
The loss is the softmax of coarse-to-fine matching (for homography pairs the dual softmax,
LoFTR's: it is what mutual nearest neighbours reward):
  coarse  every cell (homography) or reference point (3D) of image A that lands in B against
          all cells of B;
  fine    every sampled (reference) point of A against the fine cells of B within +-6 cells
          (24 px) of where it lands: the window that coarse-to-fine matching searches.
Deterministic for a seed on one thread; needs /usr/bin/python3 with python3-torch, python3-onnx
and python3-opencv (Debian). Runs on CPU: 3000 steps of 4 homography pairs took 13 minutes on
2 cores, 3000 steps of 2 homography + 2 3D pairs 32 minutes (beside other work).

Outputs: NET.onnx (input "image": 1 x 3 x H x W RGB in [0, 1] normalized by ImageNet's mean and
std, as vloc's learned preprocessing does with --dense-mean/--dense-std left at their
defaults; outputs "coarse" 1 x 128 x H/16 x W/16 and "fine" 1 x 64 x H/4 x W/4) and
NET.onnx.json (the training settings, the loss curve and the data it was trained on).
"""
import argparse
import glob
import json
import math
import os
import sys
import time

try:
    import cv2
    import numpy as np
    import torch
    import torch.nn as nn
    import torch.nn.functional as F
except ImportError as e:
    sys.exit(f"train_dense_net: {e.name} is missing: run it with /usr/bin/python3 and "
             "apt-get install python3-torch python3-onnx python3-opencv")

MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


class DenseNet(nn.Module):
    """Fine map at stride 4 (receptive field 27 px), coarse map at stride 16 (135 px)."""

    def __init__(self, fine_dim=64, coarse_dim=128):
        super().__init__()

        def conv(i, o, k=3, s=1):
            return nn.Sequential(nn.Conv2d(i, o, k, s, k // 2), nn.ReLU(inplace=True))

        self.stem = nn.Sequential(conv(3, 24, 5, 2), conv(24, 32), nn.MaxPool2d(2),
                                  conv(32, 48), conv(48, 64))
        self.fine_head = nn.Conv2d(64, fine_dim, 1)
        self.mid = nn.Sequential(nn.MaxPool2d(2), conv(64, 96), conv(96, 128), nn.MaxPool2d(2),
                                 conv(128, 128), conv(128, 128))
        self.coarse_head = nn.Conv2d(128, coarse_dim, 1)

    def forward(self, x):
        f = self.stem(x)
        fine = self.fine_head(f)
        coarse = self.coarse_head(self.mid(f))
        return coarse, fine


def list_images(dataset):
    root = os.path.join(dataset, "mapping", "sensors", "records_data")
    files = sorted(p for ext in ("png", "jpg", "jpeg") for p in
                   glob.glob(os.path.join(root, "**", "*." + ext), recursive=True)
                   if not p.endswith(".depth.png") and "/depth" not in p)
    if not files:
        sys.exit(f"train_dense_net: no images under {root}")
    return files


def read_rows(path):
    with open(path) as f:
        return [[v.strip() for v in line.split(",")] for line in f
                if line.strip() and not line.startswith("#")]


def quat_to_rot(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_database(dataset, depth_scale=0.001):
    """The mapping part's pinhole images with depth (kapture; vloc-synth's 16-bit PNG depth in
    millimetres): path, K (COLMAP pixels), cam_from_world R, t, depth map in metres."""
    sensors = os.path.join(dataset, "mapping", "sensors")
    cams = {r[0]: r for r in read_rows(os.path.join(sensors, "sensors.txt")) if r[2] == "camera"}
    rigs = {}
    if os.path.exists(os.path.join(sensors, "rigs.txt")):
        for r in read_rows(os.path.join(sensors, "rigs.txt")):
            rigs[(r[0], r[1])] = (quat_to_rot(*map(float, r[2:6])), np.array(r[6:9], float))
    traj = {}
    for r in read_rows(os.path.join(sensors, "trajectories.txt")):
        traj[(r[0], r[1])] = (quat_to_rot(*map(float, r[2:6])), np.array(r[6:9], float))
    depth = {r[0]: r[2] for r in read_rows(os.path.join(sensors, "records_depth.txt"))}
    data = os.path.join(sensors, "records_data")
    out = []
    for ts, dev, path in read_rows(os.path.join(sensors, "records_camera.txt")):
        cam = cams[dev]
        if cam[3] not in ("SIMPLE_PINHOLE", "PINHOLE") or ts not in depth:
            continue
        p = list(map(float, cam[4:]))
        f = (p[2], p[2]) if cam[3] == "SIMPLE_PINHOLE" else (p[2], p[3])
        c = p[3:5] if cam[3] == "SIMPLE_PINHOLE" else p[4:6]
        if (ts, dev) in traj:
            R, t = traj[(ts, dev)]
        else:  # the rig's pose and the sensor's place on it
            rig = next(k for k in rigs if k[1] == dev and (ts, k[0]) in traj)
            Rr, tr = traj[(ts, rig[0])]
            Rs, tsr = rigs[rig]  # rigs hold sensor_from_rig: cam_from_world = it * rig_from_world
            R, t = Rs @ Rr, Rs @ tr + tsr
        d = cv2.imread(os.path.join(data, depth[ts]), cv2.IMREAD_UNCHANGED)
        if d is None:
            sys.exit(f"train_dense_net: cannot read {depth[ts]}")
        out.append({"path": os.path.join(data, path), "f": f, "c": c, "R": R, "t": t,
                    "depth": d.astype(np.float32) * depth_scale})
    return out


def read_reference_points(dataset):
    pts = {}
    path = os.path.join(dataset, "ground_truth", "query_points.txt")
    if not os.path.exists(path):
        sys.exit(f"train_dense_net: --pairs-3d needs {path}")
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = line.split()
            pts.setdefault(v[0], []).append([float(x) for x in v[1:6]])
    return {k: np.array(v) for k, v in pts.items()}


def index_3d_pairs(dataset, database, min_points=24):
    """(query image path, COLMAP->hloc query pixels, database index, hloc database pixels) for
    every query-database pair in which >= min_points reference points are seen unoccluded."""
    refs = read_reference_points(dataset)
    data = os.path.join(dataset, "query", "sensors", "records_data")
    pairs = []
    for name, v in sorted(refs.items()):
        px, world = v[:, :2] - 0.5, v[:, 2:5]
        for k, db in enumerate(database):
            pc = world @ db["R"].T + db["t"]
            z = pc[:, 2]
            front = z > 0.1
            u = db["f"][0] * pc[:, 0] / np.where(front, z, 1) + db["c"][0] - 0.5
            w = db["f"][1] * pc[:, 1] / np.where(front, z, 1) + db["c"][1] - 0.5
            h_img, w_img = db["depth"].shape
            inside = front & (u >= 8) & (u < w_img - 8) & (w >= 8) & (w < h_img - 8)
            if inside.sum() < min_points:
                continue
            iu, iv = np.round(u[inside]).astype(int), np.round(w[inside]).astype(int)
            d = db["depth"][iv, iu]
            ok = np.zeros(len(z), bool)
            ok[np.nonzero(inside)[0]] = (d > 0) & (np.abs(d - z[inside]) < 0.03 * z[inside] + 0.05)
            if ok.sum() >= min_points:
                pairs.append((os.path.join(data, name), px[ok], k, np.stack([u[ok], w[ok]], 1)))
    return pairs


def random_homography(rng, w, h):
    """A homography of the image onto itself: scale, rotation, perspective, shift."""
    s = math.exp(rng.uniform(math.log(0.7), math.log(1.8)))
    a = math.radians(rng.uniform(-12, 12))
    px, py = rng.uniform(-4e-4, 4e-4, size=2) / max(w, h) * 320
    cx, cy = w / 2, h / 2
    T1 = np.array([[1, 0, -cx], [0, 1, -cy], [0, 0, 1]], float)
    R = np.array([[s * math.cos(a), -s * math.sin(a), 0], [s * math.sin(a), s * math.cos(a), 0],
                  [px, py, 1]], float)
    shift = rng.uniform(-0.15, 0.15, size=2) * (w, h)
    T2 = np.array([[1, 0, cx + shift[0]], [0, 1, cy + shift[1]], [0, 0, 1]], float)
    return T2 @ R @ T1


def photometric(rng, img):
    """Another light: per-channel gain, gamma, blur, noise (uint8 RGB in, float [0, 1] out)."""
    x = img.astype(np.float32) / 255.0
    x = x * rng.uniform(0.6, 1.4) * rng.uniform(0.85, 1.15, size=3)[None, None, :]
    x = np.clip(x, 0, 1) ** rng.uniform(0.7, 1.4)
    if rng.uniform() < 0.4:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.3, 1.2))
    x = x + rng.normal(0, rng.uniform(0, 0.02), size=x.shape).astype(np.float32)
    return np.clip(x, 0, 1).astype(np.float32)


def make_pair(rng, img, crop):
    h, w = img.shape[:2]
    H = random_homography(rng, w, h)
    warped = cv2.warpPerspective(img, H, (w, h), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT)
    valid = cv2.warpPerspective(np.ones((h, w), np.uint8), H, (w, h), flags=cv2.INTER_NEAREST)
    ch, cw = crop
    ya, xa = rng.integers(0, h - ch + 1), rng.integers(0, w - cw + 1)
    yb, xb = rng.integers(0, h - ch + 1), rng.integers(0, w - cw + 1)
    # H in crop coordinates: B_crop = shift_b * H * shift_a^-1
    Sa = np.array([[1, 0, xa], [0, 1, ya], [0, 0, 1]], float)
    Sb = np.array([[1, 0, -xb], [0, 1, -yb], [0, 0, 1]], float)
    Hc = Sb @ H @ Sa
    a = photometric(rng, img[ya:ya + ch, xa:xa + cw])
    b = photometric(rng, warped[yb:yb + ch, xb:xb + cw])
    vb = valid[yb:yb + ch, xb:xb + cw]
    return a, b, Hc, vb


def to_tensor(x):
    t = torch.from_numpy(x).permute(2, 0, 1)
    return (t - torch.tensor(MEAN)[:, None, None]) / torch.tensor(STD)[:, None, None]


def project(H, pts):
    p = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ H.T
    return p[:, :2] / p[:, 2:3]


def sample(fmap, pts, size):
    """Bilinear descriptors of a C x h x w map at pixel points (hloc pixels, centre = +0.5)."""
    h, w = size
    g = torch.from_numpy(pts.astype(np.float32)).clone()
    g[:, 0] = (g[:, 0] + 0.5) / w * 2 - 1
    g[:, 1] = (g[:, 1] + 0.5) / h * 2 - 1
    d = F.grid_sample(fmap[None], g[None, None], align_corners=False)[0, :, 0]  # C x N
    return F.normalize(d, dim=0)


def cell_centres(rows, cols, stride):
    ys, xs = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    return np.stack([(xs.ravel() + 0.5) * stride - 0.5, (ys.ravel() + 0.5) * stride - 0.5], 1)


def fine_window_loss(da, fb, land, window, temperature):
    """Descriptors da (C x n) of points of A against the fine cells of B (fb, C x h x w) within
    +-window cells of where they land (hloc pixels); the target is the cell they land in."""
    rb, cbf = fb.shape[1:]
    fbn = F.normalize(fb, dim=0)
    cx = np.floor((land[:, 0] + 0.5) / 4).astype(int)
    cy = np.floor((land[:, 1] + 0.5) / 4).astype(int)
    offs = np.arange(-window, window + 1)
    gy = np.clip(cy[:, None, None] + offs[None, :, None], 0, rb - 1)
    gx = np.clip(cx[:, None, None] + offs[None, None, :], 0, cbf - 1)
    flat = torch.from_numpy((gy * cbf + gx).reshape(len(land), -1))
    cand = fbn.reshape(fbn.shape[0], -1)[:, flat]  # C x n x k
    sim = torch.einsum("cn,cnk->nk", da, cand) / temperature
    centre = (2 * window + 1) * window + window  # the window's centre: the cell it lands in
    return F.cross_entropy(sim, torch.full((len(land),), centre, dtype=torch.long))


def pair_loss(ca, fa, cb, fb, Hc, vb, crop, rng, temperature, fine_points, window):
    ch, cw = crop
    # Coarse: A's cells landing inside B (on valid pixels) against all of B's cells.
    rows, cols = ca.shape[1:]
    centres = cell_centres(rows, cols, 16)
    land = project(Hc, centres)
    inside = (land[:, 0] >= 8) & (land[:, 0] < cw - 8) & (land[:, 1] >= 8) & (land[:, 1] < ch - 8)
    idx = np.nonzero(inside)[0]
    losses = []
    if len(idx) >= 4:
        li = land[idx].round().astype(int)
        ok = vb[li[:, 1], li[:, 0]] > 0
        idx, land_i = idx[ok], land[idx][ok]
    if len(idx) >= 4:
        da = F.normalize(ca.reshape(ca.shape[0], -1)[:, idx], dim=0)  # C x n
        db = F.normalize(cb.reshape(cb.shape[0], -1), dim=0)  # C x m
        rb, cbc = cb.shape[1:]
        tgt_c = np.clip((land_i[:, 0] + 0.5) // 16, 0, cbc - 1).astype(int)
        tgt_r = np.clip((land_i[:, 1] + 0.5) // 16, 0, rb - 1).astype(int)
        target = torch.from_numpy(tgt_r * cbc + tgt_c)
        sim = da.t() @ db / temperature  # n x m
        # Dual softmax: the match must be the best in its row and in its column.
        log_p = F.log_softmax(sim, 1) + F.log_softmax(sim, 0)
        losses.append(-log_p[torch.arange(len(idx)), target].mean())
    # Fine: points of A against B's fine cells within the window around where they land.
    pts = np.stack([rng.uniform(0, cw - 1, fine_points), rng.uniform(0, ch - 1, fine_points)], 1)
    land = project(Hc, pts)
    m = window * 4
    inside = (land[:, 0] >= m) & (land[:, 0] < cw - m) & (land[:, 1] >= m) & (land[:, 1] < ch - m)
    pts, land = pts[inside], land[inside]
    if len(pts) >= 4:
        li = land.round().astype(int)
        ok = vb[li[:, 1], li[:, 0]] > 0
        pts, land = pts[ok], land[ok]
    if len(pts) >= 4:
        losses.append(fine_window_loss(sample(fa, pts, crop), fb, land, window, temperature))
    return sum(losses) / len(losses) if losses else None


def pair_loss_3d(ca, fa, cb, fb, pa, pb, size_a, size_b, temperature, window):
    """Reference points pa of image A (hloc pixels) seen at pb in image B."""
    rb, cbc = cb.shape[1:]
    m = window * 4
    h, w = size_b
    keep = (pb[:, 0] >= m) & (pb[:, 0] < w - m) & (pb[:, 1] >= m) & (pb[:, 1] < h - m)
    keep &= ((pb[:, 0] + 0.5) // 16 < cbc) & ((pb[:, 1] + 0.5) // 16 < rb)
    pa, pb = pa[keep], pb[keep]
    if len(pa) < 4:
        return None
    losses = []
    da = sample(ca, pa, size_a)
    db = F.normalize(cb.reshape(cb.shape[0], -1), dim=0)
    target = torch.from_numpy(((pb[:, 1] + 0.5) // 16 * cbc + (pb[:, 0] + 0.5) // 16).astype(int))
    losses.append(F.cross_entropy(da.t() @ db / temperature, target))
    losses.append(fine_window_loss(sample(fa, pa, size_a), fb, pb, window, temperature))
    return sum(losses) / len(losses)


def export(model, path, height, width):
    model.eval()
    dummy = torch.zeros(1, 3, height, width)
    torch.onnx.export(model, dummy, path, input_names=["image"], output_names=["coarse", "fine"],
                      opset_version=11, dynamic_axes={"image": {2: "h", 3: "w"}})


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", required=True, help="kapture dataset whose mapping images train")
    ap.add_argument("--output", required=True, help="NET.onnx to write")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--batch", type=int, default=4, help="pairs per step")
    ap.add_argument("--crop", default="192x256", help="HxW of the training crops")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--temperature", type=float, default=0.05)
    ap.add_argument("--fine-points", type=int, default=256)
    ap.add_argument("--window", type=int, default=6, help="fine search window, +- cells")
    ap.add_argument("--pairs-3d", type=int, default=0,
                    help="3D query-database pairs per step (needs the dataset's query part and "
                    "ground_truth/query_points.txt)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=0, help="0 = all cores")
    ap.add_argument("--minutes", type=float, default=0, help="stop after this long (0 = no limit)")
    args = ap.parse_args()
    try:
        ch, cw = (int(v) for v in args.crop.lower().split("x"))
    except ValueError:
        sys.exit(f"train_dense_net: --crop must be HxW (e.g. 192x256), not {args.crop!r}")
    if (args.steps < 1 or args.batch < 0 or args.pairs_3d < 0 or args.batch + args.pairs_3d < 1
            or ch < 64 or cw < 64 or ch % 16 or cw % 16):
        sys.exit("train_dense_net: needs --steps >= 1, --batch + --pairs-3d >= 1 and a crop of "
                 "multiples of 16 px, at least 64")
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads or os.cpu_count())
    rng = np.random.default_rng(args.seed)
    files = list_images(args.dataset)
    images = []
    for f in files:
        im = cv2.imread(f, cv2.IMREAD_COLOR)
        if im is None:
            sys.exit(f"train_dense_net: cannot read {f}")
        if im.shape[0] < ch or im.shape[1] < cw:
            sys.exit(f"train_dense_net: {f} is smaller than the {args.crop} crop")
        images.append(cv2.cvtColor(im, cv2.COLOR_BGR2RGB))
    pairs_3d, database = [], []
    if args.pairs_3d:
        try:
            database = read_database(args.dataset)
            pairs_3d = index_3d_pairs(args.dataset, database)
        except (OSError, KeyError, IndexError, ValueError, StopIteration) as e:
            sys.exit(f"train_dense_net: {args.dataset}: unreadable kapture records or reference "
                     f"points ({type(e).__name__}: {e})")
        if not pairs_3d:
            sys.exit("train_dense_net: no query-database pair sees enough reference points")
        print(f"train_dense_net: {len(pairs_3d)} 3D query-database pairs "
              f"(median {int(np.median([len(p[1]) for p in pairs_3d]))} points)", flush=True)
    print(f"train_dense_net: {len(images)} images from {args.dataset}, {args.steps} steps of "
          f"{args.batch} pairs ({args.crop}) + {args.pairs_3d} 3D pairs, "
          f"{torch.get_num_threads()} threads", flush=True)
    model = DenseNet()
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    warmup = max(1, min(100, args.steps // 10))
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: min(1.0, (k + 1) / warmup) * 0.5 * (
        1 + math.cos(math.pi * min(1.0, k / args.steps))))
    curve, start, running = [], time.time(), None
    step = 0
    for step in range(1, args.steps + 1):
        model.train()
        batch = [make_pair(rng, images[rng.integers(len(images))], (ch, cw))
                 for _ in range(args.batch)]
        losses = []
        if batch:
            ca, fa = model(torch.stack([to_tensor(a) for a, _, _, _ in batch]))
            cb, fb = model(torch.stack([to_tensor(b) for _, b, _, _ in batch]))
        for i, (_, _, Hc, vb) in enumerate(batch):
            loss = pair_loss(ca[i], fa[i], cb[i], fb[i], Hc, vb, (ch, cw), rng,
                             args.temperature, args.fine_points, args.window)
            if loss is not None:
                losses.append(loss)
        for _ in range(args.pairs_3d):
            qpath, pa, k, pb = pairs_3d[rng.integers(len(pairs_3d))]
            qa = cv2.imread(qpath, cv2.IMREAD_COLOR)
            ib = cv2.imread(database[k]["path"], cv2.IMREAD_COLOR)
            if qa is None or ib is None:
                sys.exit(f"train_dense_net: cannot read {qpath} or {database[k]['path']}")
            xa = to_tensor(photometric(rng, cv2.cvtColor(qa, cv2.COLOR_BGR2RGB)))[None]
            xb = to_tensor(photometric(rng, cv2.cvtColor(ib, cv2.COLOR_BGR2RGB)))[None]
            (ca3, fa3), (cb3, fb3) = model(xa), model(xb)
            loss = pair_loss_3d(ca3[0], fa3[0], cb3[0], fb3[0], pa, pb, qa.shape[:2], ib.shape[:2],
                                args.temperature, args.window)
            if loss is not None:
                losses.append(loss)
        if not losses:
            continue
        loss = sum(losses) / len(losses)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        running = loss.item() if running is None else 0.98 * running + 0.02 * loss.item()
        if step % 25 == 0 or step == args.steps:
            elapsed = time.time() - start
            curve.append({"step": step, "loss": round(running, 4), "seconds": round(elapsed, 1)})
            print(f"step {step}/{args.steps}  loss {running:.3f}  {elapsed / 60:.1f} min",
                  flush=True)
        if args.minutes and time.time() - start > args.minutes * 60:
            print(f"train_dense_net: stopping at step {step}: --minutes {args.minutes} reached")
            break
    tmp = args.output + ".tmp"
    export(model, tmp, 480, 640)
    import onnx  # noqa: E402  (checks the export before it replaces anything)
    onnx.checker.check_model(onnx.load(tmp))
    os.replace(tmp, args.output)
    meta = {"format": "vloc.dense_net_training", "version": 1, "dataset": args.dataset,
            "images": len(images), "steps_done": step, "args": vars(args), "curve": curve,
            "inputs": "image: 1x3xHxW RGB, [0,1], ImageNet mean/std",
            "outputs": {"coarse": "stride 16, 128-D", "fine": "stride 4, 64-D"},
            "seconds": round(time.time() - start, 1)}
    with open(args.output + ".json.tmp", "w") as f:
        json.dump(meta, f, indent=1)
    os.replace(args.output + ".json.tmp", args.output + ".json")
    print(f"train_dense_net: wrote {args.output} ({step} steps, {meta['seconds'] / 60:.1f} min)")


if __name__ == "__main__":
    main()
