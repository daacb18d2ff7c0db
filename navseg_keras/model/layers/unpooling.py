"""Max-unpooling with TFLite builtin ops only, and the exact forms the export traces instead.

ENet's decoder unpools with the positions of the encoder's max-pool. ``max_pool_with_argmax``
needs the Flex delegate, so :class:`MaxUnpooling2D` recomputes the positions from the tensor
that was pooled (the first maximum of each 2x2 window, as argmax picks on ties). Training uses
EQUAL; while an export traces, ``navseg_keras.export.rewrites.delegated_unpooling`` sets a sharpness on
each layer, which swaps EQUAL + CAST (not taken by XNNPACK) for a delegated comparison, and for
float graphs the phase-space form.
"""

from navseg_keras.model.layers.common import SERIALIZATION_PACKAGE
from navseg_keras.tfkeras import keras, tf

ops = keras.ops
layers = keras.layers



def _phases_and_window_max(pool_input):
    """The four 2x2 phases of ``pool_input`` along channels, and each window's max repeated 4x."""
    phases = tf.nn.space_to_depth(pool_input, 2)  # channels: [top-left, top-right, bottom-left, bottom-right]
    # MAX_POOL_2D rather than MAXIMUM ops: XNNPACK delegates it in int8 too.
    window_max = ops.max_pool(pool_input, 2, 2, padding="valid")
    return phases, ops.concatenate([window_max] * 4, axis=-1)


def window_max_gap(pool_input):
    """The largest gap between a 2x2 window's maximum and another of its values (a scalar)."""
    phases, window_max = _phases_and_window_max(pool_input)
    return ops.max(window_max - phases)


def first_max_mask(pool_input, sharpness=None):
    """0/1 mask at ``pool_input``'s size: 1 at each 2x2 window's first maximum (row-major).

    This is the position ``tf.nn.max_pool_with_argmax`` picks on ties. ReLU activations are full
    of tied zeros, so a plain ``x == upsample(max)`` mask would mark several positions.

    With ``sharpness`` k, "is the maximum" is ``relu(1 - (max(k x) - k x))`` instead of EQUAL +
    CAST, which XNNPACK does not delegate (they split the graph in two). It is exact wherever
    every value below its window's max lies at least ``1 / k`` below it: with k = 2**64 in
    float32, and in int8 with k = 255 / (largest gap), where one quantization step is at least
    that far (the export sets it; see ``navseg_keras.export.rewrites.delegated_unpooling``).
    """
    if sharpness is None:
        phases, window_max = _phases_and_window_max(pool_input)
        # One comparison for the four phases keeps the ops XNNPACK cannot take to one EQUAL + CAST.
        is_max = ops.cast(ops.equal(phases, window_max), pool_input.dtype)
    else:
        # Scaled first, so that in int8 one step of the scaled tensor is at least 1. Compared at
        # full resolution: a SUB of SPACE_TO_DEPTH's output stays float in the int8 converter.
        scaled = pool_input * sharpness
        gap = nearest_upsample2x(ops.max_pool(scaled, 2, 2, padding="valid")) - scaled
        is_max = tf.nn.space_to_depth(ops.relu(1.0 - gap), 2)
    eq_a, eq_b, eq_c, eq_d = ops.split(is_max, 4, axis=-1)
    one_b = eq_b * (1.0 - eq_a)
    taken = eq_a + one_b
    one_c = eq_c * (1.0 - taken)
    # eq_d is 1 wherever a, b and c are not the max; using it keeps the int8 SPLIT in int8 (the
    # converter leaves a SPLIT with an unused output in float).
    one_d = eq_d * (1.0 - taken - one_c)
    return tf.nn.depth_to_space(ops.concatenate([eq_a, one_b, one_c, one_d], axis=-1), 2)


def unpool_in_phase_space(updates, pool_input, sharpness):
    """``nearest_upsample2x(updates) * first_max_mask(pool_input, sharpness)``, with fewer passes.

    The mask stays in SPACE_TO_DEPTH's phase layout and each phase multiplies ``updates`` at
    the low resolution; one DEPTH_TO_SPACE at the end. On 0/1 values the tie rule is
    ``relu(b - a)``, ``max(a, b)``...: one op per step. Float exports only: the int8 converter
    leaves a SUB of SPACE_TO_DEPTH's output in float (see ``first_max_mask``).
    """
    # The gap is scaled, not the input: a gap too large for the dtype becomes inf, and
    # relu(1 - inf) = 0 still says "not the max" (fp16 exports use a sharpness of 2**15).
    phases, window_max = _phases_and_window_max(pool_input)
    eq_a, eq_b, eq_c, eq_d = ops.split(ops.relu(1.0 - (window_max - phases) * sharpness), 4, axis=-1)
    taken = ops.maximum(eq_a, eq_b)
    taken_c = ops.maximum(taken, eq_c)
    firsts = (eq_a, ops.relu(eq_b - eq_a), ops.relu(eq_c - taken), ops.relu(eq_d - taken_c))
    return tf.nn.depth_to_space(ops.concatenate([first * updates for first in firsts], axis=-1), 2)


def nearest_upsample2x(x):
    """Nearest-neighbour 2x upsampling as CONCATENATION + DEPTH_TO_SPACE (both XNNPACK-delegated;
    Keras UpSampling2D lowers to TILE and a nearest resize is not delegated)."""
    return tf.nn.depth_to_space(ops.concatenate([x] * 4, axis=-1), 2)


@keras.saving.register_keras_serializable(package=SERIALIZATION_PACKAGE)
class MaxUnpooling2D(layers.Layer):
    """Places each value at the position of its 2x2 window's maximum in the pooled tensor.

    Equal to unpooling with the indices of ``tf.nn.max_pool_with_argmax`` (ties go to the first
    maximum in row-major order), but built from SPACE_TO_DEPTH, MAX_POOL_2D, EQUAL, MUL and
    DEPTH_TO_SPACE, which are TFLite builtins. The values are upsampled and multiplied with the
    mask once at full resolution, so an int8 model requantizes nothing on the way.

    Input shape:
        ``[updates, pool_input]``: ``(batch, H/2, W/2, C)`` and ``(batch, H, W, C)``, where
        ``pool_input`` is the tensor that was max-pooled (2x2, stride 2).

    Output shape:
        ``(batch, H, W, C)``.

    Example:
        >>> x = keras.random.normal((1, 4, 4, 3))
        >>> pooled = keras.layers.MaxPooling2D(2)(x)
        >>> MaxUnpooling2D()([pooled, x]).shape
        TensorShape([1, 4, 4, 3])
    """

    # Set only while an export traces the model (navseg_keras.export.rewrites.delegated_unpooling).
    sharpness = None
    phase_space = False

    def call(self, inputs):
        updates, pool_input = inputs
        if self.phase_space and self.sharpness is not None:
            return unpool_in_phase_space(updates, pool_input, self.sharpness)
        return nearest_upsample2x(updates) * first_max_mask(pool_input, self.sharpness)

    def compute_output_shape(self, input_shape):
        return tuple(input_shape[1])
