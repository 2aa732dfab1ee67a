#!/usr/bin/python3
"""convert.py changeit3d-partseg: ChangeIt3D's shape-part predictor as its evaluation loads
it (models/shape_part_segmentors.py load_shape_net_parts_segmentor: a state dict saved with
torch.save, file best_seg_model_<class>.pth, loaded into PointNetDenseCls(k=n_parts[class],
feature_transform=False)). The network is rebuilt below from the facts of ChangeIt3D's
vendored class (changeit3d/external_tools/part_segmentation_pytorch/pointnet/model.py:
STN3d, PointNetfeat(global_feat=False), PointNetDenseCls; layer names and widths, the
forward with log_softmax over view(-1, k), the (pred, trans, trans_feat) tuple). The input
is prepared as all_metrics.py pc_transform_for_part_predictor does (swap axes [0, 2, 1],
then center_in_unit_sphere). C++ PointNetSeg (tools/bpc-forward) against that class."""
import os
import sys

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402


class STN3d(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1, self.conv2, self.conv3 = nn.Conv1d(3, 64, 1), nn.Conv1d(64, 128, 1), nn.Conv1d(128, 1024, 1)
        self.fc1, self.fc2, self.fc3 = nn.Linear(1024, 512), nn.Linear(512, 256), nn.Linear(256, 9)
        self.relu = nn.ReLU()
        self.bn1, self.bn2, self.bn3 = nn.BatchNorm1d(64), nn.BatchNorm1d(128), nn.BatchNorm1d(1024)
        self.bn4, self.bn5 = nn.BatchNorm1d(512), nn.BatchNorm1d(256)

    def forward(self, x):
        b = x.size(0)
        for conv, bn in ((self.conv1, self.bn1), (self.conv2, self.bn2), (self.conv3, self.bn3)):
            x = F.relu(bn(conv(x)))
        x = torch.max(x, 2, keepdim=True)[0].view(-1, 1024)
        x = F.relu(self.bn4(self.fc1(x)))
        x = F.relu(self.bn5(self.fc2(x)))
        x = self.fc3(x) + torch.tensor([1, 0, 0, 0, 1, 0, 0, 0, 1], dtype=torch.float32).view(1, 9).repeat(b, 1)
        return x.view(-1, 3, 3)


class PointNetfeat(nn.Module):
    """global_feat=False, feature_transform=False (the part predictor's configuration)."""

    def __init__(self):
        super().__init__()
        self.stn = STN3d()
        self.conv1, self.conv2, self.conv3 = nn.Conv1d(3, 64, 1), nn.Conv1d(64, 128, 1), nn.Conv1d(128, 1024, 1)
        self.bn1, self.bn2, self.bn3 = nn.BatchNorm1d(64), nn.BatchNorm1d(128), nn.BatchNorm1d(1024)

    def forward(self, x):
        n = x.size(2)
        trans = self.stn(x)
        x = torch.bmm(x.transpose(2, 1), trans).transpose(2, 1)
        x = F.relu(self.bn1(self.conv1(x)))
        pointfeat = x
        x = F.relu(self.bn2(self.conv2(x)))
        x = self.bn3(self.conv3(x))  # no ReLU before the max-pool
        x = torch.max(x, 2, keepdim=True)[0].view(-1, 1024)
        x = x.view(-1, 1024, 1).repeat(1, 1, n)
        return torch.cat([x, pointfeat], 1), trans, None


class PointNetDenseCls(nn.Module):
    def __init__(self, k):
        super().__init__()
        self.k = k
        self.feature_transform = False
        self.feat = PointNetfeat()
        self.conv1, self.conv2 = nn.Conv1d(1088, 512, 1), nn.Conv1d(512, 256, 1)
        self.conv3, self.conv4 = nn.Conv1d(256, 128, 1), nn.Conv1d(128, k, 1)
        self.bn1, self.bn2, self.bn3 = nn.BatchNorm1d(512), nn.BatchNorm1d(256), nn.BatchNorm1d(128)

    def forward(self, x):
        b, n = x.size(0), x.size(2)
        x, trans, trans_feat = self.feat(x)
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = self.conv4(x).transpose(2, 1).contiguous()
        x = F.log_softmax(x.view(-1, self.k), dim=-1).view(b, n, self.k)
        return x, trans, trans_feat


def part_predictor_input(pc):
    """all_metrics.py pc_transform_for_part_predictor on a float32 (N, 3) cloud."""
    pc = np.hstack([pc[:, 0:1], pc[:, 2:3], pc[:, 1:2]]).astype(np.float32)
    for axis in range(3):
        pc[:, axis] -= (np.max(pc[:, axis]) + np.min(pc[:, axis])) / 2.0
    pc /= np.max(np.sqrt(np.sum(pc ** 2, axis=1)))
    return pc


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.changeit3d_partseg")
    d = testlib.tempdir(args, "c3dseg")
    k = 4  # ShapeNetParts.n_parts['chair']
    net = models.randomize(PointNetDenseCls(k), seed=71, scale=1.5).eval()
    g = torch.Generator().manual_seed(72)
    # A ShapeTalk-frame cloud (Y up, radius about 0.4), 2048 points as Test-6 feeds it.
    cloud = ((torch.rand(2048, 3, generator=g) - 0.5) * torch.tensor([0.5, 0.8, 0.6])).numpy()
    x = part_predictor_input(cloud)
    with torch.no_grad():
        ref_logp, ref_trans, ref_tf = net(torch.from_numpy(x).t()[None])
    ck.true("upstream forward returns (pred, trans, None)", ref_tf is None)
    ref_logp, ref_trans = ref_logp[0].numpy(), ref_trans[0].numpy()

    pth = os.path.join(d, "best_seg_model_chair.pth")
    torch.save(net.state_dict(), pth)  # what load_shape_net_parts_segmentor torch.load()s
    print("state dict file, class from the file name")
    testlib.convert("changeit3d-partseg", pth, "--out", d + os.sep, subprocess_=True)
    out = os.path.join(d, "changeit3d-partseg-chair.safetensors")
    kind, cfg = testlib.config_of(out)
    ck.equal("kind / k / shape_class", [kind, cfg["k"], cfg["shape_class"]], ["pointnet-seg", k, "chair"])
    ck.equal("ChangeIt3D part order", cfg["parts"], ["back", "seat", "leg", "arm"])
    t, _ = testlib.load_safetensors(out)
    sd = net.state_dict()
    want = [n for n in sd if not n.endswith("num_batches_tracked")]
    ck.equal("state dict names (num_batches_tracked dropped)", sorted(t), sorted(want))
    back = PointNetDenseCls(k)
    missing = back.load_state_dict({n: torch.from_numpy(np.array(v)) for n, v in t.items()}, strict=False)
    ck.true("reloads into the upstream class", not missing.unexpected_keys and
            all(m.endswith("num_batches_tracked") for m in missing.missing_keys))
    r = testlib.forward(args.bpc_forward, "pointnet-seg", out, {"points": x}, d, "seg")
    ck.close("log_probs (C++ vs ChangeIt3D's class)", r["log_probs"], ref_logp)
    err = float(np.max(np.abs(r["log_probs"] - ref_logp)))
    ck.true("log_probs absolute error <= 1e-4", err <= 1e-4, "%.3g" % err)
    ck.close("trans", r["trans"], ref_trans)
    agree = float(np.mean(r["labels"] == ref_logp.argmax(-1)))
    ck.true("labels = shape_net_parts_segmentor_inference argmax", agree == 1.0, "%.4f agree" % agree)

    print("DataParallel prefix, --class")
    wrapped = os.path.join(d, "lamp_predictor.pth")
    torch.save({"module." + n: v for n, v in sd.items()}, wrapped)
    testlib.convert("changeit3d-partseg", wrapped, "--class", "lamp", "--out", d + os.sep, quiet=True)
    kind, cfg = testlib.config_of(os.path.join(d, "changeit3d-partseg-lamp.safetensors"))
    ck.equal("lamp: k 4", cfg["k"], 4)
    ck.equal("lamp: ChangeIt3D lamp parts", cfg["parts"], ["floor-base", "shade", "canopy", "body"])

    print("refusals")
    p = testlib.convert("changeit3d-partseg", pth, "--class", "table", "--out", os.path.join(d, "x.safetensors"),
                        expect=2, quiet=True)
    ck.true("k = 4 refused for table (n_parts 3)", "has 3" in p.stderr, p.stderr.strip())
    p = testlib.convert("changeit3d-partseg", wrapped, "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("no class in the name and no --class", "--class" in p.stderr)
    ft = dict(sd)
    ft["feat.fstn.conv1.weight"] = torch.zeros(64, 64, 1)
    torch.save(ft, os.path.join(d, "best_seg_model_chair.pt"))
    p = testlib.convert("changeit3d-partseg", os.path.join(d, "best_seg_model_chair.pt"),
                        "--out", os.path.join(d, "x.safetensors"), expect=2, quiet=True)
    ck.true("feature_transform=True refused", "feature transform" in p.stderr)
    ck.true("nothing written on refusal", not os.path.exists(os.path.join(d, "x.safetensors")))
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
