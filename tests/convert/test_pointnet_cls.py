#!/usr/bin/python3
"""convert.py pointnet-cls: ShapeTalk's classifier as changeit3d ships it, a whole pickled
PointcloudClassifier (torch.save of the module, classes from packages the converter does
not have) plus class_name_to_idx.pkl; and a bare state dict. C++ ShapeClassifier logits
and FPD's fc2 features against PyTorch."""
import os
import pickle
import sys
import types

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402
import testlib  # noqa: E402

CLASSES = ["airplane", "bag", "bathtub", "bed", "bench", "bookshelf", "bottle", "bowl", "cabinet", "cap", "chair",
           "clock", "display", "dresser", "faucet", "flowerpot", "guitar", "helmet", "knife", "lamp", "mug", "person",
           "pistol", "plant", "scissors", "skateboard", "sofa", "table", "trashbin", "vase"]


def as_changeit3d(net):
    """Re-home the classes under changeit3d's module paths so torch.save pickles them by
    those names, as train_test_pc_clf.py does."""
    made = {}
    for modname, cls in (("changeit3d.models.pointcloud_classifier", models.PointcloudClassifier),
                         ("changeit3d.models.point_net", models.PointNetEncoder)):
        m = types.ModuleType(modname)
        sub = type(cls.__name__ if cls is models.PointcloudClassifier else "PointNet", (cls,), {"__module__": modname})
        setattr(m, sub.__name__, sub)
        sys.modules[modname] = m
        made[cls] = sub
    for name in ("changeit3d", "changeit3d.models"):
        sys.modules.setdefault(name, types.ModuleType(name))
    net.__class__ = made[models.PointcloudClassifier]
    net.encoder.__class__ = made[models.PointNetEncoder]
    return net


def forget_changeit3d():
    for name in [n for n in sys.modules if n == "changeit3d" or n.startswith("changeit3d.")]:
        del sys.modules[name]


def main():
    args = testlib.parse_args()
    ck = testlib.Checks("convert.pointnet_cls")
    d = testlib.tempdir(args, "cls")
    net = models.randomize(models.PointcloudClassifier(30), seed=41, scale=2.0).eval()
    g = torch.Generator().manual_seed(42)
    pc = torch.rand(3, 3, 512, generator=g) - 0.5
    with torch.no_grad():
        ref_logits = net({"pointcloud": pc})["class_logits"].numpy()
        _, _, ref_fc2 = net.features(pc)
    sd = net.state_dict()

    folder = os.path.join(d, "all_shapetalk_classes")
    os.makedirs(folder)
    pkl = os.path.join(folder, "best_model.pkl")
    torch.save(as_changeit3d(net), pkl)
    forget_changeit3d()
    cmap = {c: i for i, c in enumerate(CLASSES)}
    with open(os.path.join(folder, "class_name_to_idx.pkl"), "wb") as f:
        pickle.dump(cmap, f)

    print("whole pickled module + class_name_to_idx.pkl beside it")
    p = testlib.convert("pointnet-cls", pkl, "--out", d + os.sep, subprocess_=True)
    ck.true("read without changeit3d installed (stand-ins)", "changeit3d.models.pointcloud_classifier" in p.stderr)
    out = os.path.join(d, "pointnet-cls-shapetalk.safetensors")
    kind, cfg = testlib.config_of(out)
    ck.equal("kind / n_classes", [kind, cfg["n_classes"]], ["pointnet-cls", 30])
    ck.equal("classes in index order", cfg["class_names"], CLASSES)
    t, _ = testlib.load_safetensors(out)
    want = [n for n in sd if not n.endswith("num_batches_tracked")]
    ck.equal("state dict names (num_batches_tracked dropped)", sorted(t), sorted(want))
    ck.true("values copied exactly", all(np.array_equal(t[n], sd[n].numpy()) for n in want))
    r = testlib.forward(args.bpc_forward, "pointnet-cls", out, {"points": pc.numpy()}, d, "cls")
    ck.close("class logits (C++)", r["logits"], ref_logits)
    ck.close("fc2 features, FPD's hook (C++)", r["fc2"], ref_fc2.numpy())

    print("bare state dict, classes from --class-map / default")
    torch.save(models.PointcloudClassifier(30).state_dict(), os.path.join(d, "sd.pt"))
    p = testlib.convert("pointnet-cls", os.path.join(d, "sd.pt"), "--out", os.path.join(d, "sd.safetensors"), quiet=True)
    ck.true("default: the 30 ShapeTalk classes alphabetically", "alphabetical" in p.stderr)
    ck.equal("default classes", testlib.config_of(os.path.join(d, "sd.safetensors"))[1]["class_names"], sorted(CLASSES))

    print("refusals")
    torch.save(models.PointNetDenseCls(4).state_dict(), os.path.join(d, "seg.pt"))
    p = testlib.convert("pointnet-cls", os.path.join(d, "seg.pt"), expect=2, quiet=True)
    ck.true("a part segmenter refused", "part segmenter" in p.stderr)
    torch.save(models.PointcloudClassifier(5).state_dict(), os.path.join(d, "five.pt"))
    p = testlib.convert("pointnet-cls", os.path.join(d, "five.pt"), expect=2, quiet=True)
    ck.true("5 classes without a class map refused", "--class-map" in p.stderr)
    if not args.keep:
        import shutil
        shutil.rmtree(d)
    ck.finish()


if __name__ == "__main__":
    main()
