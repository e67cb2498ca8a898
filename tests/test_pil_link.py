"""The framed serial protocol (docs/protocol.md): Python and the C firmware/link agree byte for
byte, the C target side handles loss, duplicates and corruption, and its frame parser survives
100,000 random byte streams under AddressSanitizer and UndefinedBehaviorSanitizer."""

from __future__ import annotations

import math
import shutil
import struct
import subprocess

import numpy as np
import pytest

from rfpt.experiments import load_scenario
from rfpt.export import export_scenario
from rfpt.pil import _protocol as proto
from rfpt.pil import build_fuzzer, build_host_link
from rfpt.pil._device import DeviceSimulator, HostLinkLibrary

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")

FUZZ_STREAMS = 100_000


@pytest.fixture(scope="module")
def header(tmp_path_factory):
    out = tmp_path_factory.mktemp("pil-link")
    return export_scenario(load_scenario("vdp_double_compartment_noisy"), out)["header"]


@pytest.fixture(scope="module")
def clib(header, tmp_path_factory) -> HostLinkLibrary:
    return HostLinkLibrary(build_host_link(header, "double", tmp_path_factory.mktemp("b")))


def _device(clib: HostLinkLibrary) -> DeviceSimulator:
    return DeviceSimulator(clib.lib._name, fd=-1)


def test_crc16_is_ccitt_false_in_both_implementations(clib):
    assert proto.crc16(b"123456789") == 0x29B1  # the catalogued check value
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 7, 100, 419):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert clib.crc16(data) == proto.crc16(data)


@pytest.mark.parametrize("n", [0, 1, 2, 253, 254, 255, 256, 508, 509, 700])
def test_cobs_round_trip_and_agreement(clib, n):
    rng = np.random.default_rng(n)
    data = rng.integers(0, 256, n, dtype=np.uint8)
    data[rng.random(n) < 0.1] = 0
    raw = data.tobytes()
    enc = proto.cobs_encode(raw)
    assert b"\x00" not in enc
    assert clib.cobs_encode(raw) == enc
    assert proto.cobs_decode(enc) == raw
    assert clib.cobs_decode(enc) == raw
    assert len(enc) <= n + n // 254 + 1


def test_cobs_rejects_what_is_not_cobs(clib):
    for bad in (b"\x05\x01", b"\x03\x00\x01", b"\x00"):
        with pytest.raises(proto.ProtocolError):
            proto.cobs_decode(bad)
        assert clib.cobs_decode(bad) is None


def _cycle(seq=7, n=2, params=(), derivatives=False) -> proto.Cycle:
    joints = tuple(proto.JointSample(q=0.1 * j - 1e-17, q_nominal=math.pi * j,
                                     dq_nominal=-2.5 + j, ddq_nominal=1e300 * (j + 1),
                                     dq=float("nan") if j else 3.0, ddq=-0.0)
                   for j in range(n))
    return proto.Cycle(seq, 1.234, 1e-3, joints, params, derivatives)


@pytest.mark.parametrize("params", [(), ((2, 2.5e5),), ((15, 4096.0), (16, 768.0), (17, 48.0))])
@pytest.mark.parametrize("derivatives", [False, True])
def test_python_encodes_c_decodes_the_cycle(clib, params, derivatives):
    c = _cycle(params=params, derivatives=derivatives)
    payload = c.encode()
    wire = proto.frame(payload)
    assert clib.frame(payload) == wire  # the same bytes on the wire
    body = clib.unframe(wire[:-1])
    assert body == payload
    err, flat = clib.decode_cycle(body)
    assert err == 0
    assert flat[0] == 7 and flat[1] == 2 and flat[3] == 1.234 and flat[4] == 1e-3
    for j, s in enumerate(c.joints):  # q, dq, ddq, q_nom, dq_nom, ddq_nom, bit for bit
        got = flat[5 + 6 * j:11 + 6 * j]
        want = [s.q, s.dq if derivatives else 0.0, s.ddq if derivatives else 0.0,
                s.q_nominal, s.dq_nominal, s.ddq_nominal]
        assert np.array_equal(got, want, equal_nan=True)
        assert [struct.pack("<d", x) for x in got] == [struct.pack("<d", x) for x in want]
    assert flat[17] == len(params)  # after 2 joints of 6: the updates
    for i, update in enumerate(params):
        assert tuple(flat[18 + 2 * i:20 + 2 * i]) == update
    # and the C encoder writes the same payload back
    assert clib.encode_cycle(flat) == payload
    assert proto.decode(clib.encode_cycle(flat)).encode() == payload


def test_c_encodes_python_decodes_the_reply(clib):
    r = proto.Reply(seq=0xFFFFFFFE, flags=proto.FLAG_GAP, crc_errors=65535, cycles=123456,
                    u=(1.5e-300, -7.25, float("inf")), fault=(0, 3, 1))
    payload = clib.encode_reply(r)
    assert payload == proto.encode_reply(r)
    back = proto.decode(proto.unframe(clib.frame(payload)[:-1]))
    assert back == r
    err, flat = clib.decode_reply(proto.encode_reply(r))
    assert err == 0 and flat[0] == r.seq and flat[3] == 65535 and flat[4] == 123456
    assert list(flat[5:11]) == [1.5e-300, 0, -7.25, 3, math.inf, 1]


def test_one_flipped_bit_is_always_rejected(clib):
    wire = proto.frame(_cycle().encode())
    for i in range(len(wire) - 1):
        for b in range(8):
            bad = bytearray(wire[:-1])
            bad[i] ^= 1 << b
            if 0 in bad:
                continue  # a split frame: two bad frames, both rejected below too
            assert clib.unframe(bytes(bad)) is None
            with pytest.raises(proto.ProtocolError):
                proto.unframe(bytes(bad))


def _replies(data: bytes) -> list:
    reader = proto.FrameReader()
    return [proto.decode(p) for p in reader.feed(data)]


def test_target_side_acts_once_and_bridges_lost_frames(clib):
    dev = _device(clib)
    (info,) = _replies(dev.feed(proto.frame(proto.hello())))
    assert isinstance(info, proto.Info) and info.dt == 1e-3 and info.real_size == 8

    def cycle(seq, q=0.01):
        c = proto.Cycle(seq, seq * 1e-3, 1e-3, (proto.JointSample(q, 0.0, 15.0, 0.0),))
        return proto.frame(c.encode())

    (r0,) = _replies(dev.feed(cycle(0)))
    assert r0.seq == 0 and r0.flags == 0 and math.isfinite(r0.u[0])
    # a duplicate is answered again, flagged, and not run a second time
    (again,) = _replies(dev.feed(cycle(0)))
    assert again.flags & proto.FLAG_DUPLICATE and again.u == r0.u
    assert dev.counters()["frames"] == 1
    # a corrupted frame is never acted on: counted and answered with an ERROR
    bad = bytearray(cycle(1))
    bad[10] ^= 0x10
    (err,) = _replies(dev.feed(bytes(bad)))
    assert isinstance(err, proto.Error) and err.code == proto.ERR_CRC and err.crc_errors == 1
    assert dev.counters() == {"crc_errors": 1, "frames": 1, "bridged": 0}
    # frames 1 and 2 lost: the target bridges them with NaN samples before cycle 3
    (r3,) = _replies(dev.feed(cycle(3)))
    assert r3.flags & proto.FLAG_GAP and r3.crc_errors == 1
    assert dev.counters()["bridged"] == 2
    # a stale frame is refused
    (stale,) = _replies(dev.feed(cycle(2)))
    assert isinstance(stale, proto.Error) and stale.code == proto.ERR_STALE
    # another dt, another joint count, another version: refused, not acted on
    wrong_dt = proto.Cycle(4, 0.0, 2e-3, (proto.JointSample(0.0, 0.0, 0.0, 0.0),))
    (e_dt,) = _replies(dev.feed(proto.frame(wrong_dt.encode())))
    assert e_dt.code == proto.ERR_DT
    (e_n,) = _replies(dev.feed(proto.frame(_cycle(seq=4, n=2).encode())))
    assert e_n.code == proto.ERR_JOINTS
    v2 = bytearray(_cycle(seq=4, n=1).encode())
    v2[0] = proto.VERSION + 7
    (e_v,) = _replies(dev.feed(proto.frame(bytes(v2))))
    assert e_v.code == proto.ERR_VERSION
    assert dev.counters()["frames"] == 2


def test_lost_frame_is_the_controllers_nan_sample(clib, header, tmp_path):
    """A gap makes the target run exactly what the C controller does with a NaN sample."""
    from rfpt.export import HostController, build_host_library

    host = HostController(build_host_library(header, "double", tmp_path))
    state = host.new_state()
    dev = _device(clib)
    nominal = (0.0, 15.0, 0.0)
    samples = [0.0, 1e-3, 4e-3, 9e-3, 1.6e-2, 2.5e-2]
    seqs = [0, 1, 2, 4, 5]  # frame 3 lost
    got = {}
    for s in seqs:
        c = proto.Cycle(s, s * 1e-3, 1e-3, (proto.JointSample(samples[s], *nominal),))
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        got[s] = r.u[0]
    for s in range(6):
        u = host.step(state, float("nan") if s == 3 else samples[s], *nominal)
        if s in got:
            assert got[s] == u


def test_parameter_update_applies_and_refuses(clib):
    dev = _device(clib)

    def send(seq, param):
        c = proto.Cycle(seq, 0.0, 1e-3, (proto.JointSample(0.01, 0.0, 0.0, 0.0),), (param,))
        return _replies(dev.feed(proto.frame(c.encode())))[0]

    assert send(0, (2, 2.0e5)).flags & proto.FLAG_PARAM_APPLIED      # K_c
    assert send(1, (5, 2.0e-3)).flags & proto.FLAG_PARAM_REJECTED   # dt: structure, fixed
    assert send(2, (3, 0.5)).flags & proto.FLAG_PARAM_REJECTED      # B_c must be +-1
    assert send(3, (4, float("nan"))).flags & proto.FLAG_PARAM_REJECTED
    c = proto.Cycle(4, 0.0, 1e-3, (proto.JointSample(0.01, 0.0, 0.0, 0.0),),
                    ((2, 3.0e5), (1, 99.0)))  # K_c with the order: all or nothing
    assert _replies(dev.feed(proto.frame(c.encode())))[0].flags & proto.FLAG_PARAM_REJECTED


def test_version_mismatch_is_reported_by_a_target_of_another_version(header, tmp_path):
    lib = HostLinkLibrary(build_host_link(header, "double", tmp_path,
                                          extra_flags=("-DRFPT_LINK_VERSION=9",)))
    dev = DeviceSimulator(lib.lib._name, fd=-1)
    reader = proto.FrameReader()
    (payload,) = reader.feed(dev.feed(proto.frame(proto.hello())))
    with pytest.raises(proto.VersionMismatch, match="target speaks version 9, this host "
                                                     "version 2"):
        proto.decode(payload)


def test_fuzzed_frame_parser_has_no_sanitizer_report(header, tmp_path):
    exe = build_fuzzer(header, tmp_path)
    proc = subprocess.run([str(exe), str(FUZZ_STREAMS), "20261215"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr
    assert f"{FUZZ_STREAMS} streams" in proc.stdout
    m = [int(x) for x in proc.stdout.split("(")[1].split(")")[0].split() if x.isdigit()]
    rejected, run = m
    assert rejected > 10_000 and run > 1_000  # both paths were exercised


@pytest.mark.parametrize("name, offset, value", [("P_K_C", 0, 2.0e5), ("P_A_C", 0, 4.0e-6),
                                                  ("P_B_C", 0, 1.0), ("P_MODEL", 0, 120.0),
                                                  ("P_GAINS", 1, 500.0)])
def test_parameter_update_is_the_python_parameter_of_that_index(clib, name, offset, value):
    """An update of packed index i changes what Python's parameter i changes: the same
    outputs, bit for bit, as the Python controller whose array is changed at that cycle and
    carried over bumplessly (rfpt_rederive, as Controller.update does; for the gains, the
    error integral absorbs the change, which needs the previous block readable on the
    target: the link builds the update in a second copy)."""
    from rfpt.controllers import _rfpt, controller_kind, controller_step

    index = getattr(_rfpt, name) + offset
    cfg = load_scenario("vdp_double_compartment_noisy").controller
    kind, size = controller_kind(cfg)
    p = cfg.pack()
    s = np.zeros(size)
    dev = _device(clib)
    rng = np.random.default_rng(index)
    for k in range(40):
        t = k * 1e-3
        y = 1.5 * math.sin(10 * t) + 1e-3 * rng.standard_normal()
        nom = (1.5 * math.sin(10 * t), 15 * math.cos(10 * t), -150 * math.sin(10 * t))
        update = ((index, value),) if k == 20 else ()
        c = proto.Cycle(k, t, 1e-3, (proto.JointSample(y, *nom),), update)
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        if update:
            assert r.flags & proto.FLAG_PARAM_APPLIED
            p_new = p.copy()
            p_new[index] = value
            _rfpt.rfpt_rederive(p, p_new, s)  # the bumpless carry-over of Controller.update
            p = p_new
        u = controller_step(kind, p, s, y, 0.0, 0.0, *nom)
        assert r.u[0] == u, (name, k)


@pytest.mark.parametrize("name, value", [("lambda", 12.0), ("lambda", 40), ("k_c", 3.0e5)])
def test_set_update_applies_atomically_like_controller_update(clib, name, value):
    """``--set NAME=VALUE`` (rfpt.pil._updates): every packed entry the config change touches
    (lambda: all gains of eq. 14) goes in one frame and is applied together; the outputs equal,
    bit for bit, a Python rfpt.Controller whose update() runs at the same cycle."""
    from rfpt import Controller
    from rfpt.pil._updates import ParamUpdate, resolve

    cfg = load_scenario("vdp_double_compartment_noisy").controller
    ctrl = Controller(cfg)
    pending = resolve(cfg, ParamUpdate(name, value, 20))
    assert pending.accepted is None and 1 <= len(pending.entries) <= proto.MAX_PARAMS
    if name == "lambda":
        assert len(pending.entries) == cfg.order  # the gains only
    dev = _device(clib)
    rng = np.random.default_rng(11)
    for k in range(60):
        t = k * 1e-3
        y = 1.5 * math.sin(10 * t) + 1e-3 * rng.standard_normal()
        nom = (1.5 * math.sin(10 * t), 15 * math.cos(10 * t), -150 * math.sin(10 * t))
        entries = pending.entries if k == 20 else ()
        c = proto.Cycle(k, t, 1e-3, (proto.JointSample(y, *nom),), entries)
        (r,) = _replies(dev.feed(proto.frame(c.encode())))
        if entries:
            assert r.flags & proto.FLAG_PARAM_APPLIED
            ctrl.update(**{"lambda_" if name == "lambda" else name: value})
        u = ctrl.step(y, *nom)
        assert r.u[0] == u, k
