"""Training collection over processes, as GAIL and DAgger collect: TorchRL's
`MultiSyncCollector` with every iteration starting from fresh episodes and one stacked
(processes x simulations, T) batch.

The workers read the policy's weights in place from shared memory (TorchRL's non-atomic
scheme, said explicitly so that a TorchRL whose default changes keeps this behaviour): the
main process changes them only between batches, while the workers wait, so no policy call
sees a mix of two versions and no private copy is made each iteration."""
from __future__ import annotations

from torchrl.collectors import MultiSyncCollector
from torchrl.weight_update import SharedMemWeightSyncScheme


def process_collector(factories: list, policy, frames_per_batch: int) -> MultiSyncCollector:
    return MultiSyncCollector(
        factories, policy, frames_per_batch=frames_per_batch, total_frames=-1,
        reset_at_each_iter=True, cat_results="stack",
        weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=False)})
