"""The paper's building blocks and ENet's bottlenecks, as serializable Keras 3 layers.

Every block is a Layer that owns named sublayers (``{block}_project``, ``{block}_dw``, ...), so
pruning, export and profiling can find each convolution from the block's name. Each block also
reports its multiply-accumulate count (``compute_macs``) from its own sublayers.

One module per concern: :mod:`~navseg_keras.model.layers.common` (activations, batch norm, checks,
MAC counting), :mod:`~navseg_keras.model.layers.encoder`, :mod:`~navseg_keras.model.layers.decoder` and
:mod:`~navseg_keras.model.layers.enet`. Max-unpooling, written with TFLite builtin ops only, is in
:mod:`navseg_keras.model.layers.unpooling`. Saved models name each block by its registered name
(``navseg_keras>FactorizedBlock``), not by module, so files saved before the split still load.
"""

from navseg_keras.model.layers.common import (
    ACTIVATIONS,
    BN_EPSILON,
    BN_MOMENTUM,
    batch_norm,
    conv_macs,
    make_activation,
)
from navseg_keras.model.layers.decoder import SkipUpsampleBlock, UpsampleBlock
from navseg_keras.model.layers.encoder import FactorizedBlock, InitialBlock
from navseg_keras.model.layers.enet import ENET_KINDS, ENetBottleneck

__all__ = ["ACTIVATIONS", "BN_EPSILON", "BN_MOMENTUM", "ENET_KINDS", "ENetBottleneck", "FactorizedBlock",
           "InitialBlock", "SkipUpsampleBlock", "UpsampleBlock", "batch_norm", "conv_macs", "make_activation"]
