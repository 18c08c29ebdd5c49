#!/usr/bin/env python3
"""Writes ROS bags of a simulated lidar2d run, for `orchard lidar2d --scans BAG` tests and benchmarks.

Input: a folder written by `orchard lidar2d simulate` (scans.csv, odometry.csv). Output, in --out:

- paper.mcap            rosbag2 MCAP, uncompressed chunks
- paper-zstd.mcap       the same with zstd-compressed chunks
- paper-lz4.mcap        the same with lz4-compressed chunks (rewritten with the `mcap` package)
- paper_db3/            rosbag2 folder: metadata.yaml + paper_db3_0.db3 (sqlite3)
- paper.bag             ROS 1 bag (uncompressed)
- paper-bz2.bag         the same with bz2-compressed chunks (rosbags' ROS 1 writer)
- paper-lz4.bag         the same with lz4-compressed chunks
- paper-late.mcap       /scan written out of stamp order: every 10th scan is recorded 3 ms after
                        the next one, as a lagging driver delivers it
- bad/                  bad inputs: no LaserScan, two LaserScan topics, LaserScan with a wrong type
                        hash (ROS 1 md5sum and a ROS 2 definition of other fields), a .db3 that is
                        no bag, an MCAP cut in the middle of a chunk

Every bag holds /scan (sensor_msgs/LaserScan, stamps = 1.7e9 s + the CSV's t_s; a no-return beam,
range 0 in the CSV, is +inf in even frames and NaN in odd ones) and /odom (nav_msgs/Odometry at
twice the scan rate: at each scan's stamp, from odometry.csv, and half-way between, interpolated).

`--large N` writes instead one uncompressed MCAP of N synthetic 2000-beam scans (with intensities)
for the read benchmark. `--patrol N --sim DIR` writes patrol.mcap: the simulated run driven up
and back its alley (every other pass in reverse) until N scans, with /odom at twice the scan
rate, for the memory benchmark of `lidar2d run` (a long bag whose map stays one alley). With
`--sweep` its scans are swept over the 0.1 s scan period (see `swept`), for the deskew measurement.

Needs: pip install rosbags mcap zstandard lz4
"""

import argparse
import csv
import math
import shutil
import sqlite3
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores.ros2_humble import (
    builtin_interfaces__msg__Time as Time,
    geometry_msgs__msg__Point as Point,
    geometry_msgs__msg__Pose as Pose,
    geometry_msgs__msg__PoseWithCovariance as PoseWithCovariance,
    geometry_msgs__msg__Quaternion as Quaternion,
    geometry_msgs__msg__Twist as Twist,
    geometry_msgs__msg__TwistWithCovariance as TwistWithCovariance,
    geometry_msgs__msg__Vector3 as Vector3,
    nav_msgs__msg__Odometry as Odometry,
    sensor_msgs__msg__LaserScan as LaserScan,
    std_msgs__msg__Header as Header,
)

EPOCH_NS = 1_700_000_000 * 10**9
SCAN = 'sensor_msgs/msg/LaserScan'
ODOM = 'nav_msgs/msg/Odometry'
TS2 = get_typestore(Stores.ROS2_HUMBLE)
TS1 = get_typestore(Stores.ROS1_NOETIC)


def read_sim(folder):
    """Scans as (frame, t_s, angles, ranges) and odometry as (t_s, x, y, yaw)."""
    scans = []
    with open(folder / 'scans.csv', newline='') as f:
        for row in csv.DictReader(f):
            frame = int(row['frame'])
            if not scans or scans[-1][0] != frame:
                scans.append((frame, float(row['t_s']), [], []))
            scans[-1][2].append(float(row['angle_rad']))
            scans[-1][3].append(float(row['range_m']))
    odo = []
    with open(folder / 'odometry.csv', newline='') as f:
        for row in csv.DictReader(f):
            odo.append((float(row['t_s']), float(row['x']), float(row['y']), float(row['yaw'])))
    return scans, odo


def stamp(ns):
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def scan_msg(frame, t_s, angles, ranges, frame_id='laser'):
    n = len(angles)
    rng = np.array(ranges, dtype=np.float32)
    no_return = rng == 0.0
    rng[no_return] = np.inf if frame % 2 == 0 else np.nan
    inc = (angles[-1] - angles[0]) / (n - 1)
    ns = EPOCH_NS + round(t_s * 1e9)
    return ns, LaserScan(
        header=Header(stamp=stamp(ns), frame_id=frame_id),
        angle_min=angles[0],
        angle_max=angles[-1],
        angle_increment=inc,
        time_increment=0.1 / n,
        scan_time=0.1,
        range_min=0.05,
        range_max=40.0,
        ranges=rng,
        intensities=np.zeros(0, dtype=np.float32),
    )


def odom_msg(t_s, x, y, yaw):
    ns = EPOCH_NS + round(t_s * 1e9)
    cov = np.zeros(36, dtype=np.float64)
    return ns, Odometry(
        header=Header(stamp=stamp(ns), frame_id='odom'),
        child_frame_id='base_link',
        pose=PoseWithCovariance(
            pose=Pose(
                position=Point(x=x, y=y, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
            ),
            covariance=cov,
        ),
        twist=TwistWithCovariance(
            twist=Twist(linear=Vector3(x=0.0, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0)),
            covariance=cov,
        ),
    )


def odometry_20hz(odo):
    """The odometry at each sample and half-way to the next (yaw interpolated the short way)."""
    out = []
    for k, (t, x, y, yaw) in enumerate(odo):
        out.append((t, x, y, yaw))
        if k + 1 < len(odo):
            t1, x1, y1, yaw1 = odo[k + 1]
            d = math.remainder(yaw1 - yaw, 2 * math.pi)
            out.append(((t + t1) / 2, (x + x1) / 2, (y + y1) / 2, yaw + d / 2))
    return out


def messages(scans, odo, late=False):
    """(topic, log time ns, message) in recording order."""
    out = []
    for s in scans:
        ns, m = scan_msg(*s)
        out.append(('/scan', ns + 2_000_000, m))
    if late:
        # Every 10th scan is delivered 3 ms after the next one: the file (and log time) order of
        # /scan is then not its stamp order.
        for j in range(0, len(out) - 1, 10):
            out[j] = (out[j][0], out[j + 1][1] + 3_000_000, out[j][2])
    for o in odometry_20hz(odo):
        ns, m = odom_msg(*o)
        out.append(('/odom', ns + 1_000_000, m))
    out.sort(key=lambda e: e[1])
    return out


def write_ros2(path, msgs, storage):
    with Writer2(path, version=8, storage_plugin=storage) as w:
        conns = {}
        for topic, typ in [('/scan', SCAN), ('/odom', ODOM)]:
            conns[topic] = (w.add_connection(topic, typ, typestore=TS2), typ)
        for topic, ns, m in msgs:
            conn, typ = conns[topic]
            w.write(conn, ns, TS2.serialize_cdr(m, typ))


def ros2_storage_compressed(path, msgs):
    """rosbags writes zstd-compressed MCAP chunks with its storage compression mode."""
    w = Writer2(path, version=8, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with w:
        conns = {t: (w.add_connection(t, ty, typestore=TS2), ty) for t, ty in [('/scan', SCAN), ('/odom', ODOM)]}
        for topic, ns, m in msgs:
            conn, typ = conns[topic]
            w.write(conn, ns, TS2.serialize_cdr(m, typ))


def single_mcap(folder, dest):
    """Moves the one .mcap of a rosbag2 folder to `dest` and removes the folder."""
    mcap = next(Path(folder).glob('*.mcap'))
    shutil.move(mcap, dest)
    shutil.rmtree(folder)


def rewrite_lz4(src, dest):
    """Rewrites an MCAP with lz4 chunks (rosbags writes none) using the `mcap` package."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with open(src, 'rb') as fin, open(dest, 'wb') as fout:
        reader = make_reader(fin)
        w = Writer(fout, compression=CompressionType.LZ4, chunk_size=256 * 1024)
        w.start(profile='ros2', library='orchard make-bags')
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time, message.sequence)
        w.finish()


def write_ros1(path, msgs, md5_scan=None, compression=None):
    w = Writer1(path)
    if compression is not None:
        w.set_compression(compression)
    with w:
        conns = {}
        for topic, typ in [('/scan', 'sensor_msgs/msg/LaserScan'), ('/odom', 'nav_msgs/msg/Odometry')]:
            if md5_scan and topic == '/scan':
                msgdef, _ = TS1.generate_msgdef(typ)
                conns[topic] = (w.add_connection(topic, typ, msgdef=msgdef, md5sum=md5_scan), typ)
            else:
                conns[topic] = (w.add_connection(topic, typ, typestore=TS1), typ)
        for topic, ns, m in msgs:
            conn, typ = conns[topic]
            w.write(conn, ns, TS1.serialize_ros1(m1(m, typ), typ))


def m1(m, typ):
    """A ROS 2 message as its ROS 1 twin (the header gains seq; time is secs/nsecs)."""
    t1 = TS1.types
    h = t1['std_msgs/msg/Header'](
        seq=0, stamp=t1['builtin_interfaces/msg/Time'](sec=m.header.stamp.sec, nanosec=m.header.stamp.nanosec),
        frame_id=m.header.frame_id,
    )
    if typ == SCAN:
        return t1[SCAN](
            header=h, angle_min=m.angle_min, angle_max=m.angle_max, angle_increment=m.angle_increment,
            time_increment=m.time_increment, scan_time=m.scan_time, range_min=m.range_min,
            range_max=m.range_max, ranges=m.ranges, intensities=m.intensities,
        )
    p = m.pose.pose
    g = t1
    return g[ODOM](
        header=h, child_frame_id=m.child_frame_id,
        pose=g['geometry_msgs/msg/PoseWithCovariance'](
            pose=g['geometry_msgs/msg/Pose'](
                position=g['geometry_msgs/msg/Point'](x=p.position.x, y=p.position.y, z=p.position.z),
                orientation=g['geometry_msgs/msg/Quaternion'](
                    x=p.orientation.x, y=p.orientation.y, z=p.orientation.z, w=p.orientation.w),
            ),
            covariance=m.pose.covariance,
        ),
        twist=g['geometry_msgs/msg/TwistWithCovariance'](
            twist=g['geometry_msgs/msg/Twist'](
                linear=g['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                angular=g['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
            ),
            covariance=m.twist.covariance,
        ),
    )


def bad_bags(out, scans, odo):
    bad = out / 'bad'
    bad.mkdir()
    few = messages(scans[:20], odo[:20])
    # No LaserScan: odometry only.
    tmp = out / 'tmp_noscan'
    with Writer2(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/odom', ODOM, typestore=TS2)
        for topic, ns, m in few:
            if topic == '/odom':
                w.write(c, ns, TS2.serialize_cdr(m, ODOM))
    single_mcap(tmp, bad / 'no-scan.mcap')
    # Two LaserScan topics.
    tmp = out / 'tmp_two'
    with Writer2(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        a = w.add_connection('/scan_front', SCAN, typestore=TS2)
        b = w.add_connection('/scan_rear', SCAN, typestore=TS2)
        for topic, ns, m in few:
            if topic == '/scan':
                w.write(a, ns, TS2.serialize_cdr(m, SCAN))
                w.write(b, ns + 1000, TS2.serialize_cdr(m, SCAN))
    single_mcap(tmp, bad / 'two-scans.mcap')
    # A LaserScan whose definition is another message's (fields of a PointStamped).
    other = get_typestore(Stores.EMPTY)
    from rosbags.typesys import get_types_from_msg
    other.register(get_types_from_msg('std_msgs/Header header\nfloat64 x\nfloat64 y\n', SCAN))
    other.register({k: TS2.fielddefs[k] for k in ['std_msgs/msg/Header', 'builtin_interfaces/msg/Time']})
    tmp = out / 'tmp_mismatch'
    with Writer2(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/scan', SCAN, typestore=other)
        Fake = other.types[SCAN]
        for k in range(5):
            m = Fake(header=Header(stamp=stamp(EPOCH_NS + k * 10**8), frame_id='laser'), x=1.0, y=2.0)
            w.write(c, EPOCH_NS + k * 10**8, other.serialize_cdr(m, SCAN))
    single_mcap(tmp, bad / 'wrong-type.mcap')
    # ROS 1: LaserScan connection with a foreign md5sum.
    write_ros1(bad / 'wrong-md5.bag', few, md5_scan='0123456789abcdef0123456789abcdef')
    # A .db3 that is no bag.
    con = sqlite3.connect(bad / 'not-a-bag.db3')
    con.execute('CREATE TABLE fruit(name TEXT, kg REAL)')
    con.execute("INSERT INTO fruit VALUES ('apple', 0.2)")
    con.commit()
    con.close()
    # An MCAP cut in the middle of a chunk: the uncompressed bag's first 60 % of bytes.
    data = (out / 'paper.mcap').read_bytes()
    (bad / 'truncated.mcap').write_bytes(data[: len(data) * 6 // 10])


def large(out, n):
    """An uncompressed MCAP of n synthetic 2000-beam scans with intensities."""
    tmp = out / 'tmp_large'
    rng = np.random.default_rng(1)
    base = rng.uniform(0.5, 25.0, 2000).astype(np.float32)
    with Writer2(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/scan', SCAN, typestore=TS2)
        angles = [-math.pi + k * 2 * math.pi / 2000 for k in (0, 1999)]
        template = None
        for k in range(n):
            ns, m = scan_msg(k, k * 0.025, [angles[0]] + [0.0] * 1998 + [angles[1]], base)
            m.intensities = base
            if template is None:
                template = bytearray(TS2.serialize_cdr(m, SCAN))
            # Only the stamp changes (offset 4: sec, 8: nanosec after the 4-byte CDR header).
            template[4:8] = (ns // 10**9).to_bytes(4, 'little')
            template[8:12] = (ns % 10**9).to_bytes(4, 'little')
            w.write(c, ns, bytes(template))
    single_mcap(tmp, out / 'large.mcap')


def swept(scans):
    """The scans as a spinning sensor would take them over one scan period: beam i at a fraction
    w = i/n of the way to the next scan's pose, its range blended between the two scans' ranges
    of that beam ((1-w)·r_k + w·r_k+1; at a depth edge (> 0.3 m apart) or a no-return, the range
    of the scan nearer in time). An approximation of re-casting each beam (the simulator casts a
    scan from one pose), good on smooth surfaces."""
    out = []
    for k, (frame, t, angles, ranges) in enumerate(scans):
        nxt = scans[k + 1][3] if k + 1 < len(scans) else ranges
        n = len(ranges)
        r = []
        for i, (a, b) in enumerate(zip(ranges, nxt)):
            w = i / n
            if a == 0.0 or b == 0.0 or abs(a - b) > 0.3:
                r.append(a if w < 0.5 else b)
            else:
                r.append((1 - w) * a + w * b)
        out.append((frame, t, angles, r))
    return out


def patrol(out, scans, odo, n, sweep=False):
    """patrol.mcap: the run forwards, then backwards, ... until n scans (stamps always rising);
    with `sweep`, the scans swept (see `swept`)."""
    if sweep:
        scans = swept(scans)
    dt = scans[1][1] - scans[0][1]
    templates = []
    for s in scans:
        _, m = scan_msg(*s)
        templates.append(bytearray(TS2.serialize_cdr(m, SCAN)))
    tmp = out / 'tmp_patrol'
    with Writer2(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        cs = w.add_connection('/scan', SCAN, typestore=TS2)
        co = w.add_connection('/odom', ODOM, typestore=TS2)
        k = 0
        while k < n:
            leg = (k // len(scans)) % 2
            order = range(len(scans)) if leg == 0 else range(len(scans) - 1, -1, -1)
            for i in order:
                if k >= n:
                    break
                t = k * dt
                ns = EPOCH_NS + round(t * 1e9)
                b = templates[i]
                b[4:8] = (ns // 10**9).to_bytes(4, 'little')
                b[8:12] = (ns % 10**9).to_bytes(4, 'little')
                _, x, y, yaw = odo[i]
                j = i + 1 if leg == 0 else i - 1
                _, x1, y1, yaw1 = odo[min(max(j, 0), len(odo) - 1)]
                for h, (ox, oy, oyaw) in enumerate([(x, y, yaw), ((x + x1) / 2, (y + y1) / 2,
                                                     yaw + math.remainder(yaw1 - yaw, 2 * math.pi) / 2)]):
                    ons, om = odom_msg(t + h * dt / 2, ox, oy, oyaw)
                    if h == 0:
                        w.write(co, ons + 1_000_000, TS2.serialize_cdr(om, ODOM))
                        w.write(cs, ns + 2_000_000, bytes(b))
                    else:
                        w.write(co, ons + 1_000_000, TS2.serialize_cdr(om, ODOM))
                k += 1
    single_mcap(tmp, out / 'patrol.mcap')


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--sim', type=Path, help='folder of `orchard lidar2d simulate` output')
    ap.add_argument('--out', type=Path, required=True)
    ap.add_argument('--large', type=int, default=0, help='write large.mcap of N scans instead')
    ap.add_argument('--patrol', type=int, default=0, help='write patrol.mcap of N scans instead')
    ap.add_argument('--sweep', action='store_true', help='--patrol: scans swept over 0.1 s')
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.large:
        large(a.out, a.large)
        return
    if a.patrol:
        patrol(a.out, *read_sim(a.sim), a.patrol, a.sweep)
        return
    scans, odo = read_sim(a.sim)
    msgs = messages(scans, odo)
    tmp = a.out / 'tmp_plain'
    write_ros2(tmp, msgs, StoragePlugin.MCAP)
    single_mcap(tmp, a.out / 'paper.mcap')
    tmp = a.out / 'tmp_zstd'
    ros2_storage_compressed(tmp, msgs)
    single_mcap(tmp, a.out / 'paper-zstd.mcap')
    rewrite_lz4(a.out / 'paper.mcap', a.out / 'paper-lz4.mcap')
    tmp = a.out / 'tmp_late'
    write_ros2(tmp, messages(scans, odo, late=True), StoragePlugin.MCAP)
    single_mcap(tmp, a.out / 'paper-late.mcap')
    write_ros2(a.out / 'paper_db3', msgs, StoragePlugin.SQLITE3)
    write_ros1(a.out / 'paper.bag', msgs)
    write_ros1(a.out / 'paper-bz2.bag', msgs, compression=Writer1.CompressionFormat.BZ2)
    write_ros1(a.out / 'paper-lz4.bag', msgs, compression=Writer1.CompressionFormat.LZ4)
    bad_bags(a.out, scans, odo)


if __name__ == '__main__':
    main()
