"""Write the fuzz targets' seed corpus (fuzz/corpus/TARGET/seed*): small, valid inputs of every layout each parser
knows, so fuzzing starts past the magic bytes. Deterministic; run from the repository root:
    python3 fuzz/make_seeds.py
numpy and scipy write the binary seeds (scipy.io.savemat, scipy.io.wavfile, numpy.save), the others are text."""
import io
import os
import shutil

import numpy as np
import scipy.io as sio
import scipy.io.wavfile as wavfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORPUS = os.path.join(ROOT, "fuzz", "corpus")
rng = np.random.default_rng(2024)
signal = rng.standard_normal(256)


def out(target, name, data):
    folder = os.path.join(CORPUS, target)
    os.makedirs(folder, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(os.path.join(folder, name), mode) as f:
        f.write(data)


def mat_bytes(variables, compress):
    buf = io.BytesIO()
    sio.savemat(buf, variables, do_compression=compress)
    return buf.getvalue()


def mats():
    cwru = {"X097_DE_time": signal.reshape(-1, 1), "X097_FE_time": signal[::-1].reshape(-1, 1), "X097RPM": 1796.0}
    out("mat", "seed.mat", mat_bytes(cwru, False))
    out("mat", "seed-compressed.mat", mat_bytes(cwru, True))
    out("mat", "seed-classes.mat", mat_bytes({"i16": (signal * 1000).astype(np.int16), "u8": np.arange(8, dtype=np.uint8),
                                              "f32": signal.astype(np.float32), "c": np.array([1 + 2j])}, False))
    out("mat", "seed-cell.mat", mat_bytes({"cell": np.array([signal[:8], "text"], dtype=object)}, True))
    y = np.zeros((1, 2), dtype=[("Name", "O"), ("Data", "O"), ("Raster", "O")])
    y[0, 0] = ("vibration_1", signal.reshape(1, -1), "Mech_64kHz")
    y[0, 1] = ("speed", signal[:16].reshape(1, -1), "Mech_4kHz")
    paderborn = {"N15_M07_F10_KA99_1": {"Info": "synthetic", "Y": y}}
    out("mat", "seed-paderborn.mat", mat_bytes(paderborn, True))


def wavs():
    for name, data, rate in [("seed.wav", (signal * 8000).astype(np.int16), 12000),
                             ("seed-float.wav", signal.astype(np.float32), 48000),
                             ("seed-stereo.wav", np.stack([signal, -signal], 1).astype(np.int32) * 1000, 8000)]:
        buf = io.BytesIO()
        wavfile.write(buf, rate, data)
        out("wav", name, buf.getvalue())


def npys():
    for name, data in [("seed.npy", signal), ("seed-f32.npy", signal.astype(np.float32)),
                       ("seed-2d.npy", np.stack([signal, signal], 1)), ("seed-i16.npy", (signal * 100).astype(np.int16))]:
        buf = io.BytesIO()
        np.save(buf, data)
        out("npy", name, buf.getvalue())


def texts():
    out("csv_signal", "seed.csv", "".join(f"{x:.6f}\n" for x in signal[:64]))
    out("csv_signal", "seed-columns.csv", "time,de,fe\n" + "".join(f"{i / 12000:.6f},{x:.6f},{-x:.6f}\n"
                                                                 for i, x in enumerate(signal[:32])))
    shutil.copy(os.path.join(ROOT, "tests", "fixtures", "cwru", "MANIFEST.csv"), os.path.join(CORPUS, "manifest", "seed-cwru.csv"))
    out("manifest", "seed.csv", "file,label,group,rpm,sample_rate_hz,channel,start_s,end_s,geometry\n"
        "a.mat,healthy,g1,1796,12000,X097_DE_time,0,2,6205-cwru-de\n"
        "b.wav,outer_race,g2,900,51200,,,,\"9,7.94,39.04\"\n")
    for preset in ("cwru-de", "thesis-table6"):
        shutil.copy(os.path.join(ROOT, "src", "dataset", "presets", f"{preset}.toml"),
                    os.path.join(CORPUS, "dataset_spec", f"seed-{preset}.toml"))
    out("machine", "seed.toml", 'id = "pump-7"\nbearing = "6205-cwru-de"\nspeeds_rpm = [600, 900, 1200]\n'
        'sample_rate_hz = 51200\nclasses = ["healthy", "outer_race", "inner_race"]\nsensor_angle_deg = 90\n')
    out("machine", "seed-table.toml", 'id = "fan-2"\nspeed_range_rpm = [1400, 1800]\nsample_rate_hz = 12000\n'
        '[bearing]\nrolling_elements = 9\nball_diameter_mm = 7.94\npitch_diameter_mm = 39.04\ncontact_angle_deg = 0\n')
    shutil.copy(os.path.join(ROOT, "tests", "fixtures", "models", "default-format2-0b6d0ed.spall"),
                os.path.join(CORPUS, "model_file", "seed-format2.spall"))


def model_sections():
    """The second half of the model_file target's input: version byte, 16-bit metadata length, metadata, payload."""
    with open(os.path.join(ROOT, "tests", "fixtures", "models", "default-format2-0b6d0ed.spall"), "rb") as f:
        data = f.read()
    version = int.from_bytes(data[8:12], "little")
    meta_len = int.from_bytes(data[12:20], "little")
    meta = data[20:20 + meta_len]
    payload_len = int.from_bytes(data[20 + meta_len:28 + meta_len], "little")
    payload = data[28 + meta_len:28 + meta_len + payload_len]
    out("model_file", "seed-sections-format2.bin", bytes([version]) + meta_len.to_bytes(2, "little") + meta + payload)


if __name__ == "__main__":
    for target in os.listdir(CORPUS) if os.path.isdir(CORPUS) else []:
        for name in os.listdir(os.path.join(CORPUS, target)):
            if name.startswith("seed"):
                os.remove(os.path.join(CORPUS, target, name))
    for target in ("manifest", "dataset_spec", "model_file"):
        os.makedirs(os.path.join(CORPUS, target), exist_ok=True)
    mats()
    wavs()
    npys()
    texts()
    model_sections()
