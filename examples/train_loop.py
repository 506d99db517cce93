"""A training loop over a raw dataset tree with goat-data: deterministic (seeded), resumable mid-epoch
(also at another number of GPUs), DDP-aware. Copy it and put your network in place of `Net`.

    python examples/train_loop.py demo-out/dataset --steps 20 --checkpoint run.pt
    python examples/train_loop.py demo-out/dataset --steps 40 --checkpoint run.pt   # resumes
    torchrun --nproc-per-node 4 examples/train_loop.py /data/sceneflow --checkpoint run.pt

Needs PyTorch (`pip install './python[torch]'`).
"""

import argparse
import os

import torch
import torch.nn.functional as F

import goat_data


class Net(torch.nn.Module):
    """A stand-in for GOAT: disparity and occlusion logits from the two views."""

    def __init__(self):
        super().__init__()
        self.body = torch.nn.Sequential(
            torch.nn.Conv2d(6, 16, 3, padding=1), torch.nn.ReLU(),
            torch.nn.Conv2d(16, 2, 3, padding=1))

    def forward(self, left, right):
        out = self.body(torch.cat([left, right], 1))
        return F.softplus(out[:, 0]), out[:, 1]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("root", help="a dataset tree (any layout goat-data scans) or a manifest")
    p.add_argument("--steps", type=int, default=100, help="stop after this many steps in all")
    p.add_argument("--batch-size", type=int, default=2)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--crop", type=int, nargs=2, default=(256, 512), metavar=("H", "W"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkpoint", default="checkpoint.pt")
    args = p.parse_args()

    torch.manual_seed(args.seed)  # the network's initialisation; the data's order is the sampler's
    if "RANK" in os.environ:  # torchrun
        torch.distributed.init_process_group("gloo")
    data = goat_data.StereoDataset(args.root, crop=tuple(args.crop), seed=args.seed,
                                   augment={"ops": [{"op": "chromatic", "prob": 0.5}]})
    # Rank and world size come from torch.distributed when it is initialised.
    sampler = goat_data.StereoSampler(data, seed=args.seed)
    loader = torch.utils.data.DataLoader(
        data, batch_size=args.batch_size, sampler=sampler, num_workers=args.workers,
        collate_fn=goat_data.collate, persistent_workers=args.workers > 0)
    net = Net()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    step = 0
    if os.path.exists(args.checkpoint):
        ck = torch.load(args.checkpoint, weights_only=False)
        net.load_state_dict(ck["net"])
        opt.load_state_dict(ck["opt"])
        sampler.load_state_dict(ck["sampler"])  # the rest of the epoch, at any world size
        step = ck["step"]
    epoch = sampler.epoch
    while step < args.steps:
        for batch in loader:
            if not batch["meta"]:  # every sample of the batch skipped (on_error="skip")
                sampler.advance(len(batch["skipped"]))
                continue
            # uint8 HxWx3 -> float NCHW in 0-1.
            left = batch["img_left"].permute(0, 3, 1, 2).float() / 255
            right = batch["img_right"].permute(0, 3, 1, 2).float() / 255
            disp, occ_logit = net(left, right)
            valid = batch["valid"] & (batch["gt_disp"] < 192)   # GOAT's loss mask
            loss = F.smooth_l1_loss(disp[valid], batch["gt_disp"][valid])
            if "occu_left" in batch:   # KITTI's LiDAR frames have no mask: has_occu_left says
                has = batch.get("has_occu_left", torch.ones(len(disp), dtype=torch.bool))
                loss = loss + F.binary_cross_entropy_with_logits(
                    occ_logit[has], batch["occu_left"][has].float())
            opt.zero_grad()
            loss.backward()
            opt.step()
            # What the loop consumed (not what the workers prefetched): the resume point.
            sampler.advance(len(batch["meta"]) + len(batch["skipped"]))
            step += 1
            if step % 10 == 0 or step == args.steps:
                if not torch.distributed.is_initialized() or torch.distributed.get_rank() == 0:
                    # Atomically: a run killed while saving keeps its last checkpoint.
                    tmp = args.checkpoint + ".tmp"
                    torch.save({"net": net.state_dict(), "opt": opt.state_dict(),
                                "sampler": sampler.state_dict(), "step": step}, tmp)
                    os.replace(tmp, args.checkpoint)
                print(f"epoch {epoch} step {step} loss {loss.item():.3f}")
            if step == args.steps:
                return
        epoch += 1
        sampler.set_epoch(epoch)


if __name__ == "__main__":
    main()
