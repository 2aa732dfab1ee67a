#!/usr/bin/env python3
"""Writes the seed corpus of the fuzz targets (tests/fuzz/corpus/<target>/): small files in
each format, built byte by byte here (no third-party writers, no real shapes).
Usage: tests/fuzz/make_corpus.py [out_dir]   (default: tests/fuzz/corpus beside this file)"""
import json
import os
import struct
import sys
import zlib

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")

PTS = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.5), (0.25, -0.5, 1.0)]


def put(target, name, data):
    d = os.path.join(out, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


# ---- PLY
body = "".join(f"{x} {y} {z} {i * 60} 128 255 {i % 2}\n" for i, (x, y, z) in enumerate(PTS))
put("ply", "ascii_rgb_label.ply", "ply\nformat ascii 1.0\ncomment seed\nelement vertex 4\nproperty float x\n"
    "property float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
    "property int label\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + body + "3 0 1 2\n")
hdr = ("ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
       "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n").encode()
put("ply", "binary_le_face.ply", hdr + b"".join(struct.pack("<3f", *p) for p in PTS) + struct.pack("<B3i", 3, 0, 1, 2))
hdr = ("ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
       "property double z\nproperty ushort red\nproperty ushort green\nproperty ushort blue\nend_header\n").encode()
put("ply", "binary_be_double.ply", hdr + b"".join(struct.pack(">3d3H", *p, 1, 2, 3) for p in PTS))

# ---- PCD (ascii, binary, binary_compressed with an LZF stream of literal runs and a back reference)
head = "VERSION .7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F U I\nCOUNT 1 1 1 1 1\nWIDTH 4\nHEIGHT 1\n" \
       "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\n"
put("pcd", "ascii.pcd", head + "DATA ascii\n" + "".join(f"{x} {y} {z} {0x102030 * (i + 1)} {i}\n"
                                                        for i, (x, y, z) in enumerate(PTS)))
put("pcd", "binary.pcd", (head + "DATA binary\n").encode() +
    b"".join(struct.pack("<3fIi", *p, 0x00ff00, i) for i, p in enumerate(PTS)))


def lzf_literals(raw):
    outb = bytearray()
    for i in range(0, len(raw), 32):
        chunk = raw[i:i + 32]
        outb.append(len(chunk) - 1)
        outb += chunk
    return bytes(outb)


soa = b"".join(struct.pack("<4f", *[p[a] for p in PTS]) for a in range(3))
head3 = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\nPOINTS 4\n"
comp = lzf_literals(soa)
put("pcd", "binary_compressed.pcd", (head3 + "DATA binary_compressed\n").encode() +
    struct.pack("<II", len(comp), len(soa)) + comp)
# 16 zero bytes as one literal then a back reference of length 8 at distance 1 (twice)
rep = bytes([0]) + b"\x00" + bytes([(6 << 5) | 0, 0]) + bytes([(6 << 5) | 0, 0]) + bytes([(7 << 5) | 0, 18, 0])
put("lzf", "literal.bin", struct.pack("<I", len(soa)) + comp)
put("lzf", "backref.bin", struct.pack("<I", 1 + 8 + 8 + 27) + rep)

# ---- XYZ/TXT (the first byte picks the layout in the target)
put("xyz", "plain.xyz", b"\x00" + "".join(f"{x} {y} {z}\n" for x, y, z in PTS).encode())
put("xyz", "rgb_comma.xyz", b"\x02" + "# x,y,z,r,g,b\n".encode() +
    "".join(f"{x},{y},{z},10,20,30\n" for x, y, z in PTS).encode())
put("xyz", "normals_label.txt", b"\x00" + "".join(f"{x}\t{y}\t{z}\t0 0 1\t{i}\r\n" for i, (x, y, z) in enumerate(PTS)).encode())


# ---- NPY / NPZ
def npy(descr, shape, payload, version=1):
    h = "{'descr': '%s', 'fortran_order': False, 'shape': (%s), }" % (descr, ", ".join(map(str, shape)) + ("," if len(shape) == 1 else ""))
    pre = 10 if version == 1 else 12
    h += " " * ((64 - (pre + len(h) + 1) % 64) % 64) + "\n"
    if version == 1:
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode() + payload
    return b"\x93NUMPY\x02\x00" + struct.pack("<I", len(h)) + h.encode() + payload


f32 = b"".join(struct.pack("<3f", *p) for p in PTS)
f64rgb = b"".join(struct.pack("<6d", *p, 255, 128, 0) for p in PTS)
put("npy", "f4_n3.npy", npy("<f4", (4, 3), f32))
put("npy", "f8_n6.npy", npy("<f8", (4, 6), f64rgb, version=2))
put("npy", "f2_be.npy", npy(">f2", (2, 3), b"\x3c\x00" * 6))
put("npy", "u1_1d.npy", npy("|u1", (4,), b"\x01\x02\x03\x04"))


def zip_archive(members, deflate=False):
    outb, cd = bytearray(), bytearray()
    for name, data in members:
        crc = zlib.crc32(data)
        comp = data
        method = 0
        if deflate:
            c = zlib.compressobj(9, zlib.DEFLATED, -15)
            comp = c.compress(data) + c.flush()
            method = 8
        off = len(outb)
        nb = name.encode()
        outb += struct.pack("<IHHHHHIIIHH", 0x04034b50, 20, 0, method, 0, 0x21, crc, len(comp), len(data), len(nb), 0)
        outb += nb + comp
        cd += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014b50, 0x0314, 20, 0, method, 0, 0x21, crc, len(comp), len(data),
                          len(nb), 0, 0, 0, 0, 0, off) + nb
    cdo = len(outb)
    outb += cd + struct.pack("<IHHHHIIH", 0x06054b50, 0, 0, len(members), len(members), len(cd), cdo, 0)
    return bytes(outb)


put("npz", "shapetalk_stored.npz", zip_archive([("pointcloud.npy", npy("<f4", (4, 3), f32))]))
put("npz", "pointe_deflate.npz", zip_archive([("coords.npy", npy("<f4", (4, 3), f32)),
                                             ("R.npy", npy("<f4", (4,), b"\x00" * 16)),
                                             ("G.npy", npy("<f4", (4,), b"\x00" * 16)),
                                             ("B.npy", npy("<f4", (4,), b"\x00" * 16))], deflate=True))

# ---- OBJ
put("obj", "quad_groups.obj", "# seed\nv 0 0 0\nv 1 0 0\nv 1 1 0 0.5 0.5 0.5\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
    "g seat\nf 1/1/1 2/1/1 3/1/1\ng back\nf -4 -2 -1\nf 1 2 3 4\n")

# ---- point values (mask / labels)
put("point_values", "mask.txt", "0 1 1 0\n1\n0\n")
put("point_values", "floats.txt", "1.0\n0e0\n1E0\n")

# ---- safetensors


def safetensors(tensors, metadata):
    header, data = {}, b""
    if metadata is not None:
        header["__metadata__"] = metadata
    for name, dtype, shape, payload in tensors:
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(data), len(data) + len(payload)]}
        data += payload
    js = json.dumps(header, separators=(",", ":"))
    js += " " * ((8 - len(js) % 8) % 8)
    return struct.pack("<Q", len(js)) + js.encode() + data


cfg = json.dumps({"heads": 2, "width": 4, "layers": 1, "category": "chair", "parts": ["back", "seat"]})
put("safetensors", "model.safetensors", safetensors(
    [("w", "F32", [2, 2], struct.pack("<4f", 1, 2, 3, 4)), ("h", "F16", [2], b"\x00\x3c\x00\xc0"),
     ("b", "BF16", [1], b"\x80\x3f"), ("d", "F64", [1], struct.pack("<d", 0.5)), ("i", "I64", [1], struct.pack("<q", 7)),
     ("u", "U8", [3], b"\x01\x02\x03"), ("z", "F32", [0, 3], b"")],
    {"format": "blendedpc", "kind": "pointnet-seg", "config": cfg}))
put("safetensors", "no_metadata.safetensors", safetensors([("x", "I32", [2], struct.pack("<2i", -1, 1))], None))

# ---- CSV / ShapeTalk
st = ("source_uid,source_object_class,changeit_split,utterance,utterance_spelled,part_keywords\n"
      "chair/ShapeNet/abc,chair,test,\"the legs are longer\",the legs are longer,leg\n"
      "table/ShapeNet/d\"e,table,train,\"a \"\"quoted\"\" top\",a quoted top,top\n")
put("csv", "shapetalk.csv", st)
put("csv", "crlf.csv", "a,b\r\n1,2\r\n\"x\ny\",3\r\n")
put("shapetalk", "rows.csv", st)
put("shapetalk", "lamp.csv", "source_uid,source_object_class,changeit_split,utterance_spelled,part_manually\n"
    "lamp/ShapeNet/x,lamp,test,thinner shade,shade\n")

# ---- tokenizer prompts (UTF-8, an HTML entity, invalid bytes)
put("tokenizer", "plain.txt", "the chair legs are thinner")
put("tokenizer", "unicode.txt", "Ünïcödé chair &amp; arms — 椅子 😀")
put("tokenizer", "invalid_utf8.txt", b"chair \xff\xfe legs \xc3")

# ---- regression inputs: inputs that once hurt a reader (tests/fuzz/regressions/<target>/),
# replayed by test_fuzz_replay in every build.
reg = os.path.join(os.path.dirname(out), "regressions")


def put_reg(target, name, data):
    d = os.path.join(reg, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


# nlohmann's recursion overflowed the stack on a config nested 200,000 deep
put_reg("safetensors", "config_nested_200000.safetensors",
        safetensors([], {"config": "[" * 200000 + "]" * 200000}))
# shape x element size wrapped in 64 bits
put_reg("safetensors", "shape_2p62_f32_over_0_bytes.safetensors",
        struct.pack("<Q", 80) + b'{"t":{"dtype":"F32","shape":[4611686018427387904],"data_offsets":[0,0]}}'.ljust(80))
put_reg("safetensors", "shape_2p61p1_f64_over_8_bytes.safetensors",
        struct.pack("<Q", 80) + b'{"t":{"dtype":"F64","shape":[2305843009213693953],"data_offsets":[0,8]}}'.ljust(80) +
        b"\0" * 8)
# an element of 2^62 entries without properties looped until killed
vb = ("ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n")
put_reg("ply", "element_2p62_no_properties.ply", (vb + "element junk 4611686018427387904\nend_header\n").encode() +
        struct.pack("<6f", 0, 0, 0, 1, 1, 1))
put_reg("ply", "element_2p62_one_property.ply", (vb + "element junk 4611686018427387904\nproperty uchar v\nend_header\n").encode() +
        struct.pack("<6f", 0, 0, 0, 1, 1, 1))
# 500 bytes declaring 2^20 x 3 fields of 341 points: 4 GB allocated before reading
h = ("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1048576 1048576 1048576\nWIDTH 341\nPOINTS 341\n"
     "DATA binary_compressed\n").encode()
b = h + struct.pack("<II", 100, 341 * 12 * 1048576) + b"\x1f" * 100
put_reg("pcd", "lzf_declares_4g.pcd", b.ljust(500, b"\0"))
put_reg("pcd", "size_4294967300.pcd", b"VERSION .7\nFIELDS x y z\nSIZE 4294967300 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\n"
        b"DATA binary\n" + struct.pack("<6f", 0, 0, 0, 1, 1, 1))
put_reg("lzf", "declares_4g.bin", struct.pack("<I", 0xFFFFFFF0) + b"\x1f" * 40)
# a deflate member declaring 0xFFFFFFFE uncompressed bytes


def zip_declared(name, comp, uncomp):
    nb = name.encode()
    loc = struct.pack("<IHHHHHIIIHH", 0x04034b50, 20, 0, 8, 0, 0x21, 0, len(comp), uncomp, len(nb), 0) + nb + comp
    cd = struct.pack("<IHHHHHHIIIHHHHHII", 0x02014b50, 0x0314, 20, 0, 8, 0, 0x21, 0, len(comp), uncomp, len(nb), 0, 0, 0, 0,
                     0, 0) + nb
    return loc + cd + struct.pack("<IHHHHIIH", 0x06054b50, 0, 0, 1, 1, len(cd), len(loc), 0)


put_reg("npz", "deflate_declares_0xfffffffe.npz", zip_declared("pointcloud.npy", b"\x03" * 64, 0xFFFFFFFE))
put_reg("npy", "shape_2p40_by_3.npy", npy("<f4", (1 << 40, 3), b""))
# a mask value converted to an integer with UB
put_reg("point_values", "value_1e300.txt", "0\n1e300\n1\n")
put_reg("point_values", "value_minus_1e19.txt", "-1e19\n")
