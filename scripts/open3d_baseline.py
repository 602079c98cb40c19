#!/usr/bin/python3
"""The tool a user would pick instead of hdrslam, on an hdrslam sequence directory: Open3D's frame-to-frame RGB-D
odometry (compute_rgbd_odometry, hybrid Jacobian, default options) chained, each frame integrated into a
ScalableTSDFVolume at its odometry pose. Writes OUTDIR/trajectory.txt (TUM, camera-to-world), OUTDIR/model.ply
(the TSDF's point cloud, or mesh with --mesh) and OUTDIR/report.json (frames/s, total and per stage).

Runs on Debian's python3-open3d (0.16, CPU build) with the system interpreter: `/usr/bin/python3
scripts/open3d_baseline.py SEQDIR -o OUTDIR`. Only the legacy pipelines are used: Open3D's tensor SLAM pipeline
(open3d.t.pipelines.slam) does not run on the CPU in that build (its tracking calls Image::FilterBilateral, which
Open3D implements on the CPU only with Intel IPP, and Debian builds without IPP). The sequence is read as docs/formats.md specifies (the readers
in lib/hdrslam/io/ are the reference); bad input is one message naming the file (and line), exit status 1, and
nothing written.
"""
import argparse
import bisect
import json
import math
import os
import shutil
import sys
import time

import numpy as np
import open3d as o3d

MAX_ASSOCIATION_S = 0.02  # rgb -> depth and rgb -> ground truth (SequenceReadOptions::max_association_s)
EXPOSURE_MATCH_S = 0.001  # an exposure.txt line belongs to the rgb frame within 1 ms


class InputError(Exception):
    """Bad input: the message names the file (and line)."""


# ---------------------------------------------------------------------------------------------------------------
# Reading the sequence directory (docs/formats.md)


def read_table(path, min_fields):
    """Records of a text table as (line number, fields): '#' comments, blank lines and a trailing '\\r' ignored; a
    torn last line (no final newline and fewer than `min_fields` fields) dropped with a warning."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text")
    rows = []
    for number, line in enumerate(text.split("\n"), start=1):
        fields = line.split("#", 1)[0].rstrip("\r").split()
        if fields:
            rows.append((number, fields))
    if rows and not text.endswith("\n") and len(rows[-1][1]) < min_fields:
        print(f"warning: {path}:{rows[-1][0]}: torn last line dropped", file=sys.stderr)
        rows.pop()
    return rows


def parse_number(path, line, text, what):
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{path}:{line}: {what} '{text}' is not a number")
    if not math.isfinite(value):
        raise InputError(f"{path}:{line}: {what} must be finite (found {text})")
    return value


def check_increasing(path, line, timestamp, previous):
    if previous is not None and timestamp <= previous[0]:
        relation = "duplicate timestamp" if timestamp == previous[0] else "timestamp smaller than the previous one"
        raise InputError(f"{path}:{line}: {relation} {timestamp:.6f} (line {previous[1]}: {previous[0]:.6f})")


def read_timed_paths(path):
    """rgb.txt / depth.txt: [(timestamp, absolute image path, line)]."""
    directory = os.path.dirname(os.path.abspath(path))
    entries = []
    for line, fields in read_table(path, 2):
        if len(fields) != 2:
            raise InputError(f"{path}:{line}: expected 'timestamp path', found {len(fields)} field(s)")
        timestamp = parse_number(path, line, fields[0], "timestamp")
        check_increasing(path, line, timestamp, (entries[-1][0], entries[-1][2]) if entries else None)
        image = os.path.normpath(os.path.join(directory, fields[1]))
        if not os.path.isfile(image):
            raise InputError(f"{path}:{line}: image file '{image}' not found")
        entries.append((timestamp, image, line))
    return entries


def read_exposures(path, rgb, rgb_path):
    """exposure.txt: one (exposure_ms, gain) per rgb frame, in order, timestamps within 1 ms of the frame's."""
    records = []
    for line, fields in read_table(path, 2):
        if len(fields) not in (2, 3):
            raise InputError(f"{path}:{line}: expected 'timestamp exposure_ms [gain]', found {len(fields)} field(s)")
        timestamp = parse_number(path, line, fields[0], "timestamp")
        exposure_ms = parse_number(path, line, fields[1], "exposure_ms")
        gain = parse_number(path, line, fields[2], "gain") if len(fields) == 3 else 1.0
        if exposure_ms <= 0 or gain <= 0:
            raise InputError(f"{path}:{line}: exposure_ms and gain must be > 0")
        check_increasing(path, line, timestamp, (records[-1][0], records[-1][3]) if records else None)
        i = len(records)
        if i >= len(rgb):
            raise InputError(f"{path}:{line}: exposure line without an rgb frame ({rgb_path} has {len(rgb)} frame(s))")
        if abs(timestamp - rgb[i][0]) > EXPOSURE_MATCH_S:
            raise InputError(f"{path}:{line}: timestamp {timestamp:.6f} does not match the rgb frame at "
                             f"{rgb_path}:{rgb[i][2]} ({rgb[i][0]:.6f})")
        records.append((timestamp, exposure_ms, gain, line))
    if len(records) < len(rgb):
        raise InputError(f"{path}: no exposure line for the rgb frame at {rgb_path}:{rgb[len(records)][2]}")
    return [(r[1], r[2]) for r in records]


def read_trajectory(path):
    """TUM trajectory: [(timestamp, 4x4 world_from_camera)]."""
    poses = []
    previous = None
    for line, fields in read_table(path, 8):
        if len(fields) != 8:
            raise InputError(f"{path}:{line}: expected 'timestamp tx ty tz qx qy qz qw', found {len(fields)} field(s)")
        values = [parse_number(path, line, text, "field") for text in fields]
        check_increasing(path, line, values[0], previous)
        previous = (values[0], line)
        q = np.array(values[4:8])
        norm = np.linalg.norm(q)
        if abs(norm - 1.0) > 1e-3:
            raise InputError(f"{path}:{line}: quaternion norm {norm:.6f} is not 1 (within 1e-3)")
        x, y, z, w = q / norm
        pose = np.eye(4)
        pose[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
        pose[:3, 3] = values[1:4]
        poses.append((values[0], pose))
    return poses


def read_camera_yaml(path):
    """The keys of camera.yaml (OpenCV FileStorage YAML, flat `key: value` lines) that Open3D's pinhole model uses."""
    values = {}
    for line, fields in read_table(path, 0):
        text = " ".join(fields)
        if text.startswith("%YAML") or text == "---" or ":" not in text:
            continue
        key, value = (part.strip() for part in text.split(":", 1))
        values[key] = (value.strip('"'), line)

    def number(key, integer=False):
        if key not in values:
            raise InputError(f"{path}: missing key '{key}'")
        text, line = values[key]
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise InputError(f"{path}:{line}: key '{key}' must be {'an integer' if integer else 'a number'}")
        if not math.isfinite(value):
            raise InputError(f"{path}:{line}: key '{key}' must be finite")
        return value

    camera = {key: number(key, integer=True) for key in ("width", "height")}
    camera.update({key: number(key) for key in ("fx", "fy", "cx", "cy", "depth_scale")})
    for key in ("width", "height", "fx", "fy", "depth_scale"):
        if camera[key] <= 0:
            raise InputError(f"{path}: key '{key}' must be > 0 (found {camera[key]})")
    distortion = [key for key in ("k1", "k2", "p1", "p2", "k3") if key in values]
    if distortion and len(distortion) != 5:
        raise InputError(f"{path}: distortion needs all of k1 k2 p1 p2 k3 (or none)")
    camera["distortion"] = [number(key) for key in distortion] if distortion else None
    return camera


def nearest(times, timestamp):
    """Index into the increasing `times` of the nearest within MAX_ASSOCIATION_S (a tie goes to the earlier), or None."""
    after = bisect.bisect_left(times, timestamp)
    candidates = [i for i in (after - 1, after) if 0 <= i < len(times)]  # earlier first: it wins a tie
    best = min(candidates, key=lambda i: abs(times[i] - timestamp))
    return best if abs(times[best] - timestamp) <= MAX_ASSOCIATION_S else None


def read_sequence(directory):
    if not os.path.isdir(directory):
        raise InputError(f"{directory}: not a directory")
    join = lambda name: os.path.join(directory, name)
    if not os.path.isfile(join("camera.yaml")):
        raise InputError(f"{join('camera.yaml')}: file not found (this script takes no TUM camera preset)")
    camera = read_camera_yaml(join("camera.yaml"))
    rgb = read_timed_paths(join("rgb.txt"))
    if not rgb:
        raise InputError(f"{join('rgb.txt')}: no frame")
    depth = read_timed_paths(join("depth.txt"))
    exposures = read_exposures(join("exposure.txt"), rgb, join("rgb.txt")) if os.path.isfile(join("exposure.txt")) \
        else None
    truth = read_trajectory(join("groundtruth.txt")) if os.path.isfile(join("groundtruth.txt")) else None
    depth_times = [entry[0] for entry in depth]
    truth_times = [entry[0] for entry in truth] if truth else []
    frames = []
    for i, (timestamp, rgb_path, line) in enumerate(rgb):
        d = nearest(depth_times, timestamp) if depth_times else None
        g = nearest(truth_times, timestamp) if truth_times else None
        frames.append({"timestamp": timestamp, "rgb": rgb_path, "rgb_line": line,
                       "depth": depth[d][1] if d is not None else None,
                       "groundtruth": truth[g][1] if g is not None else None,
                       "exposure": exposures[i] if exposures else None})
    return camera, frames


def load_images(frame, camera):
    """Decoded colour (RGB8, contiguous) and depth (uint16) images of a frame, or (None, None, why not)."""
    if frame["depth"] is None:
        return None, None, f"{frame['rgb']}: no depth image within the association window"
    colour = np.asarray(o3d.io.read_image(frame["rgb"]))
    depth = np.asarray(o3d.io.read_image(frame["depth"]))
    if colour.size == 0:
        raise InputError(f"{frame['rgb']}: cannot read the image")
    if colour.ndim == 2:  # grey is replicated to three channels, alpha dropped (docs/formats.md, Images)
        colour = np.repeat(colour[:, :, None], 3, axis=2)
    if colour.dtype != np.uint8:
        raise InputError(f"{frame['rgb']}: colour images must be 8 bits per channel")
    colour = np.ascontiguousarray(colour[:, :, :3])
    if depth.dtype != np.uint16 or depth.ndim != 2:
        return None, None, f"{frame['depth']}: depth must be a 16-bit single-channel image"
    size = (camera["width"], camera["height"])
    for path, image in ((frame["rgb"], colour), (frame["depth"], depth)):
        if (image.shape[1], image.shape[0]) != size:
            return None, None, f"{path} is {image.shape[1]}x{image.shape[0]} but the camera is {size[0]}x{size[1]}"
    if not depth.any():
        return None, None, f"{frame['depth']}: the depth image is empty (all zero)"
    return colour, depth, None


# ---------------------------------------------------------------------------------------------------------------
# Writing


def pose_to_tum(timestamp, pose):
    """One TUM line; the rotation matrix -> unit quaternion (x y z w) by Shepperd's method (largest pivot)."""
    r = pose[:3, :3]
    trace = np.trace(r)
    pivots = [trace, r[0, 0], r[1, 1], r[2, 2]]
    k = int(np.argmax(pivots))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q) / np.linalg.norm(q)
    values = list(pose[:3, 3]) + list(q)
    return f"{timestamp:.6f} " + " ".join(f"{v:.9g}" for v in values) + "\n"


# ---------------------------------------------------------------------------------------------------------------


def parse_args(argv):
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="frames/s counts the processing of frames already decoded in memory (all frames are read before the "
               "first is processed, like hdrslam-reconstruct --preload): per frame, making Open3D's RGBD images "
               "from the decoded arrays (preprocess), the odometry against the previous tracked frame (odometry) and "
               "the TSDF integration (integrate). Reading files, extracting the model and writing the outputs are "
               "not counted; cpu_seconds is the CPU time (all threads) of the same processing. Open3D uses all cores "
               "(OpenMP; OMP_NUM_THREADS limits it; on a machine shared with other work OMP_WAIT_POLICY=PASSIVE keeps "
               "its threads from spinning at barriers).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("sequence", metavar="SEQDIR", help="hdrslam sequence directory (docs/formats.md)")
    parser.add_argument("-o", "--output", required=True, metavar="OUTDIR", default=argparse.SUPPRESS,
                        help="output directory, written as OUTDIR.partial/ and renamed when complete")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing OUTDIR")
    parser.add_argument("--world", choices=("first", "groundtruth"), default="first",
                        help="world frame: first (the first camera's, identity) or groundtruth (the first frame at "
                             "its groundtruth.txt pose, as hdrslam-reconstruct --world groundtruth)")
    parser.add_argument("--voxel", type=float, default=0.01, metavar="M", help="TSDF voxel size, metres")
    parser.add_argument("--sdf-trunc", type=float, default=0.04, metavar="M", help="TSDF truncation distance, metres")
    parser.add_argument("--max-depth", type=float, default=4.0, metavar="M",
                        help="depth beyond this is not integrated, metres (hdrslam's --max-depth default; Open3D's "
                             "odometry has its own default limit, also 4 m)")
    parser.add_argument("--mesh", action="store_true",
                        help="write the TSDF's triangle mesh (marching cubes) instead of its point cloud")
    parser.add_argument("--max-frames", type=int, default=0, metavar="N", help="process at most N frames (0 = all)")
    args = parser.parse_args(argv)
    for name in ("voxel", "sdf_trunc", "max_depth"):
        if not (getattr(args, name) > 0 and math.isfinite(getattr(args, name))):
            parser.error(f"--{name.replace('_', '-')} must be a finite number > 0")
    if args.sdf_trunc < args.voxel:
        parser.error("--sdf-trunc must be at least --voxel")
    if args.max_frames < 0:
        parser.error("--max-frames must be >= 0")
    return args


def run(args):
    output = os.path.normpath(args.output)
    if os.path.exists(output) and not args.overwrite:
        raise InputError(f"{output}: exists (use --overwrite to replace it)")
    camera, frames = read_sequence(args.sequence)
    if args.max_frames:
        frames = frames[:args.max_frames]
    if camera["distortion"]:
        print("warning: camera.yaml has lens distortion; Open3D's pinhole model ignores it", file=sys.stderr)
    intrinsic = o3d.camera.PinholeCameraIntrinsic(camera["width"], camera["height"], camera["fx"], camera["fy"],
                                                  camera["cx"], camera["cy"])

    # Preload: every frame decoded before the clock starts.
    loaded, skipped = [], []
    for frame in frames:
        colour, depth, problem = load_images(frame, camera)
        if problem:
            print(f"warning: skipping frame at {frame['rgb']}: {problem}", file=sys.stderr)
            skipped.append(problem)
        else:
            loaded.append((frame, colour, depth))
    if not loaded:
        raise InputError(f"{args.sequence}: no frame could be processed ({len(skipped)} skipped)")
    if args.world == "groundtruth" and loaded[0][0]["groundtruth"] is None:
        raise InputError(f"{os.path.join(args.sequence, 'groundtruth.txt')}: --world groundtruth: no pose for the "
                         f"first frame ({loaded[0][0]['rgb']})")

    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=args.voxel, sdf_trunc=args.sdf_trunc,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8)
    jacobian = o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm()
    option = o3d.pipelines.odometry.OdometryOption()
    seconds = {"preprocess": 0.0, "odometry": 0.0, "integrate": 0.0}
    trajectory, failures = [], []
    reference = None  # (intensity RGBD image, world_from_camera) of the last tracked frame
    cpu_s = 0.0  # CPU time of the processing, all threads (robust to other work on a shared machine)
    for frame, colour, depth in loaded:
        cpu_start = time.process_time()
        start = time.perf_counter()
        colour_image, depth_image = o3d.geometry.Image(colour), o3d.geometry.Image(depth)
        # The odometry works on intensity, the integration keeps colour: Open3D needs one RGBD image of each.
        gray = o3d.geometry.RGBDImage.create_from_color_and_depth(
            colour_image, depth_image, depth_scale=camera["depth_scale"], depth_trunc=args.max_depth,
            convert_rgb_to_intensity=True)
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            colour_image, depth_image, depth_scale=camera["depth_scale"], depth_trunc=args.max_depth,
            convert_rgb_to_intensity=False)
        after_preprocess = time.perf_counter()
        if reference is None:
            ok = True
            world_from_camera = frame["groundtruth"] if args.world == "groundtruth" else np.eye(4)
        else:
            # The result maps the source (this frame) onto the target (the reference): reference_from_camera.
            ok, reference_from_camera, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
                gray, reference[0], intrinsic, np.eye(4), jacobian, option)
            world_from_camera = reference[1] @ reference_from_camera
        after_odometry = time.perf_counter()
        if ok:
            volume.integrate(rgbd, intrinsic, np.linalg.inv(world_from_camera))
        end = time.perf_counter()
        cpu_s += time.process_time() - cpu_start
        seconds["preprocess"] += after_preprocess - start
        seconds["odometry"] += after_odometry - after_preprocess
        seconds["integrate"] += end - after_odometry
        if ok:
            trajectory.append(pose_to_tum(frame["timestamp"], world_from_camera))
            reference = (gray, world_from_camera)
        else:  # Open3D's odometry found no solution: like hdrslam's rejected frames, not fused, no pose written
            print(f"warning: odometry failed at {frame['rgb']}; frame not integrated", file=sys.stderr)
            failures.append(frame["rgb"])

    start = time.perf_counter()
    model = volume.extract_triangle_mesh() if args.mesh else volume.extract_point_cloud()
    extract_s = time.perf_counter() - start
    elements = len(model.vertices) if args.mesh else len(model.points)

    total_s = sum(seconds.values())
    count = len(loaded)
    report = {
        "tool": "open3d",
        "open3d_version": o3d.__version__,
        "input": os.path.abspath(args.sequence),
        "method": "compute_rgbd_odometry (hybrid Jacobian, default OdometryOption) frame to frame, chained; "
                  "ScalableTSDFVolume (RGB8) integration",
        "options": {"world": args.world, "voxel_m": args.voxel, "sdf_trunc_m": args.sdf_trunc,
                    "max_depth_m": args.max_depth, "mesh": args.mesh, "max_frames": args.max_frames},
        "cpu_count": os.cpu_count(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "summary": {
            "frames": count,
            "frames_integrated": len(trajectory),
            "frames_failed": len(failures),
            "frames_skipped": len(skipped),
            "skipped": skipped,
            "exposure_range_ms": [min(e * g for e, g in (f["exposure"] for f, _, _ in loaded)),
                                  max(e * g for e, g in (f["exposure"] for f, _, _ in loaded))]
            if loaded[0][0]["exposure"] else None,
            "seconds": total_s,
            "cpu_seconds": cpu_s,
            "frames_per_second": count / total_s if total_s > 0 else 0.0,
            "stage_seconds": seconds,
            "stage_frames_per_second": {k: (count / s if s > 0 else None) for k, s in seconds.items()},
            "mean_ms": dict({k: 1000 * s / count for k, s in seconds.items()}, total=1000 * total_s / count),
            "extract_seconds": extract_s,
            "model": "mesh" if args.mesh else "point_cloud",
            "model_vertices": elements,
        },
    }

    partial = output + ".partial"
    if os.path.exists(partial):
        shutil.rmtree(partial)
    os.makedirs(partial)
    with open(os.path.join(partial, "trajectory.txt"), "w") as f:
        f.write("# estimated by Open3D RGB-D odometry (scripts/open3d_baseline.py)\n")
        f.write("# timestamp tx ty tz qx qy qz qw (camera-to-world)\n")
        f.writelines(trajectory)
    written = (o3d.io.write_triangle_mesh if args.mesh else o3d.io.write_point_cloud)(
        os.path.join(partial, "model.ply"), model)
    if not written:
        raise InputError(f"{os.path.join(partial, 'model.ply')}: Open3D could not write the model")
    with open(os.path.join(partial, "report.json"), "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    if os.path.exists(output):
        shutil.rmtree(output)
    os.rename(partial, output)
    s = report["summary"]
    print(f"open3d: {count} frames ({len(failures)} failed, {len(skipped)} skipped), {s['frames_per_second']:.2f} "
          f"frames/s (preprocess {s['mean_ms']['preprocess']:.1f} ms, odometry {s['mean_ms']['odometry']:.1f} ms, "
          f"integrate {s['mean_ms']['integrate']:.1f} ms per frame), {elements} {s['model']} vertices; wrote {output}")


def main(argv):
    args = parse_args(argv)
    try:
        run(args)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
