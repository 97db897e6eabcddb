#!/usr/bin/env python3
"""Convert MediaPipe's selfie-segmentation .tflite model to a plain ONNX model.

The ONNX file uses only standard ONNX ops (no custom ops) that both onnxruntime
and the pure-Rust `tract-onnx` crate run.

How to rerun
------------
The program does not need this script, Python or the network: the converted
model is in the repository (crates/capture/models/selfie_segmentation.onnx,
sha256 4fbb1029...2dded) and built into the program. To convert it again, from
the repository's root:

    python3 -m venv venv && . venv/bin/activate
    pip install "tflite==2.18.0" "onnx==1.22.0" "numpy<2"
    # the .tflite comes from the mediapipe wheel (Apache-2.0):
    pip download mediapipe==0.10.14 --no-deps -d dl
    unzip -o dl/mediapipe-0.10.14-*.whl 'mediapipe/modules/selfie_segmentation/*' -d dl/mp
    python tools/convert_selfie_segmentation.py \
        dl/mp/mediapipe/modules/selfie_segmentation/selfie_segmentation.tflite \
        crates/capture/models/selfie_segmentation.onnx

The conversion is deterministic: the same inputs give the same file. The
144x256 "landscape" variant in the same folder of the wheel converts the same
way (it is not used).

Model interface produced (default --io-layout nhwc, same as the .tflite):
    input  "input"  float32 [1, H, W, 3]  RGB, values in [0, 1]  (H, W = 256, 256; landscape 144, 256)
    output "mask"   float32 [1, H, W, 1]  per-pixel person probability in [0, 1] (sigmoid already applied)
With --io-layout nchw the input is [1, 3, H, W] and the output [1, 1, H, W].

Conversion notes
----------------
* The whole graph is re-laid out to NCHW internally; weights are transposed
  offline (CONV_2D OHWI -> OIHW, DEPTHWISE [1,KH,KW,C] -> [C,1,KH,KW] with group=C).
* fp16 weights behind DEQUANTIZE ops are folded to float32 constants.
* TF "SAME" padding is turned into explicit (asymmetric) pads, computed from the
  static shapes, so no auto_pad is needed.
* Fused activations (RELU, RELU6, ...) become separate Relu / Clip nodes.
* AVERAGE_POOL_2D over the whole map (256 model) and MEAN over H,W with
  keep_dims (landscape model) -> GlobalAveragePool.
* HARD_SWISH -> x * HardSigmoid(x, alpha=1/6, beta=0.5) (by default; pass
  --hardswish-op to emit the opset-14 HardSwish op instead).
* RESIZE_BILINEAR: all three in this model are exact 2x upsamplings with
  half_pixel_centers=True. Default (--resize-as convtranspose): edge Pad by 1 +
  depthwise ConvTranspose (stride 2, 4x4 kernel = outer([.25,.75,.75,.25]) twice,
  pads 3), which is mathematically identical (max diff vs Resize 4e-6) and ~15%
  faster in tract 0.23 than its Resize. --resize-as resize emits
  Resize(mode=linear, coordinate_transformation_mode=half_pixel|align_corners|
  asymmetric) instead (also runs in tract); --resize-as dwconv emits edge Pad +
  depthwise Conv (4 phases) + DepthToSpace(CRD). Non-2x resizes always use Resize.
* MediaPipe custom op Convolution2DTransposeBias (custom_options = the raw C struct
  TfLiteTransposeConvParams {int32 padding; int32 stride_width; int32 stride_height},
  padding 1=SAME 2=VALID; weights OHWI; bias [O]) -> ConvTranspose with
  W[I,O,KH,KW], bias B, and pads following mediapipe's transpose_conv_bias.cc:
  pad_total = max(0, k - (in-1) % s - 1) (SAME) / 0 (VALID), begin = pad_total // 2,
  end = pad_total - begin, out = s*(in-1) + k - pad_total.
"""
import argparse
import struct
import sys

import numpy as np
import onnx
import tflite
from onnx import TensorProto, helper, numpy_helper

OPSET = 17

TFL_TYPES = {
    tflite.TensorType.FLOAT32: np.float32,
    tflite.TensorType.FLOAT16: np.float16,
    tflite.TensorType.INT32: np.int32,
    tflite.TensorType.INT64: np.int64,
    tflite.TensorType.UINT8: np.uint8,
    tflite.TensorType.INT8: np.int8,
}
BUILTIN_NAMES = {v: k for k, v in tflite.BuiltinOperator.__dict__.items() if not k.startswith("_")}
PAD_SAME, PAD_VALID = tflite.Padding.SAME, tflite.Padding.VALID  # 0, 1 in the schema enum
ACT = tflite.ActivationFunctionType


def options(op, cls):
    tab = op.BuiltinOptions()
    o = cls()
    o.Init(tab.Bytes, tab.Pos)
    return o


def same_pads(in_size, k, s, d=1):
    """TF SAME padding: (begin, end) for one spatial axis."""
    out = -(-in_size // s)
    eff_k = (k - 1) * d + 1
    total = max((out - 1) * s + eff_k - in_size, 0)
    return total // 2, total - total // 2


class Converter:
    def __init__(self, path, io_layout="nhwc", hardswish_op=False, resize_as="convtranspose"):
        self.buf = open(path, "rb").read()
        self.model = tflite.Model.GetRootAsModel(self.buf, 0)
        assert self.model.SubgraphsLength() == 1
        self.g = self.model.Subgraphs(0)
        self.io_layout = io_layout
        self.hardswish_op = hardswish_op
        self.resize_as = resize_as
        self.nodes, self.inits = [], []
        self.consts = {}  # tflite tensor idx -> numpy array (original tflite layout)
        self.values = {}  # tflite tensor idx -> (onnx name, NCHW shape list)
        self.uid = 0
        self.op_counts = {}

    # ---------- helpers ----------
    def name(self, base):
        self.uid += 1
        return f"{base}_{self.uid}"

    def tensor(self, i):
        return self.g.Tensors(i)

    def tshape(self, i):
        t = self.tensor(i)
        return t.ShapeAsNumpy().tolist() if t.ShapeLength() else []

    def buffer_data(self, i):
        t = self.tensor(i)
        b = self.model.Buffers(t.Buffer())
        if b is None or b.DataLength() == 0:
            if b is not None and b.Offset() > 1:  # large-model external buffer layout
                raw = self.buf[b.Offset(): b.Offset() + b.Size()]
            else:
                return None
        else:
            raw = b.DataAsNumpy().tobytes()
        return np.frombuffer(raw, dtype=TFL_TYPES[t.Type()]).reshape(self.tshape(i)).copy()

    def const(self, i):
        if i in self.consts:
            return self.consts[i]
        d = self.buffer_data(i)
        if d is None:
            raise KeyError(f"tensor {i} ({self.tensor(i).Name()}) is neither constant nor computed")
        self.consts[i] = d
        return d

    def is_const(self, i):
        return i in self.consts or (i not in self.values and self.buffer_data(i) is not None)

    def init(self, arr, base):
        n = self.name(base)
        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(arr), n))
        return n

    def node(self, op_type, inputs, base, **attrs):
        out = self.name(base)
        self.nodes.append(helper.make_node(op_type, inputs, [out], name=out, **attrs))
        self.op_counts[op_type] = self.op_counts.get(op_type, 0) + 1
        return out

    def value(self, i):
        """ONNX name (NCHW) for a tflite activation tensor or a broadcastable constant."""
        if i in self.values:
            return self.values[i][0]
        c = self.const(i).astype(np.float32)
        # NHWC-broadcast constant -> NCHW-broadcast constant
        c4 = c.reshape((1,) * (4 - c.ndim) + c.shape)
        return self.init(c4.transpose(0, 3, 1, 2), "const")

    def act(self, x, fa, base):
        if fa == ACT.NONE:
            return x
        if fa == ACT.RELU:
            return self.node("Relu", [x], base + "_relu")
        if fa == ACT.RELU6:
            return self.node("Clip", [x, self.init(np.array(0, np.float32), "zero"),
                                      self.init(np.array(6, np.float32), "six")], base + "_relu6")
        if fa == ACT.RELU_N1_TO_1:
            return self.node("Clip", [x, self.init(np.array(-1, np.float32), "m1"),
                                      self.init(np.array(1, np.float32), "p1")], base + "_relun1")
        if fa == ACT.TANH:
            return self.node("Tanh", [x], base + "_tanh")
        raise NotImplementedError(f"fused activation {fa}")

    def set_out(self, op, name, shape_nchw):
        o = op.OutputsAsNumpy()[0]
        exp = self.tshape(o)
        exp_nchw = [exp[0], exp[3], exp[1], exp[2]]
        assert list(shape_nchw) == exp_nchw, (self.tensor(o).Name(), shape_nchw, exp_nchw)
        self.values[o] = (name, list(shape_nchw))

    # ---------- ops ----------
    def conv(self, op, depthwise):
        ins = op.InputsAsNumpy()
        x, xs = self.values[ins[0]]
        w = self.const(ins[1]).astype(np.float32)
        b = self.const(ins[2]).astype(np.float32) if len(ins) > 2 and ins[2] >= 0 else None
        if depthwise:
            o = options(op, tflite.DepthwiseConv2DOptions)
            _, kh, kw, cout = w.shape
            cin = xs[1]
            assert cout == cin * o.DepthMultiplier()
            w_onnx = w.transpose(3, 0, 1, 2)  # [C*M,1,KH,KW]
            group = cin
        else:
            o = options(op, tflite.Conv2DOptions)
            cout, kh, kw, cin = w.shape
            assert cin == xs[1], (cin, xs)
            w_onnx = w.transpose(0, 3, 1, 2)  # OIHW
            group = 1
        sh, sw = o.StrideH(), o.StrideW()
        dh, dw = o.DilationHFactor(), o.DilationWFactor()
        H, W = xs[2], xs[3]
        if o.Padding() == PAD_SAME:
            pt, pb = same_pads(H, kh, sh, dh)
            pl, pr = same_pads(W, kw, sw, dw)
            oh, ow = -(-H // sh), -(-W // sw)
        else:
            pt = pb = pl = pr = 0
            oh = (H - (kh - 1) * dh - 1) // sh + 1
            ow = (W - (kw - 1) * dw - 1) // sw + 1
        inputs = [x, self.init(w_onnx, "w")] + ([self.init(b, "b")] if b is not None else [])
        y = self.node("Conv", inputs, "dwconv" if depthwise else "conv",
                      kernel_shape=[kh, kw], strides=[sh, sw], dilations=[dh, dw],
                      pads=[pt, pl, pb, pr], group=group)
        y = self.act(y, o.FusedActivationFunction(), "conv")
        self.set_out(op, y, [xs[0], cout, oh, ow])

    def transpose_conv_bias(self, op):
        ins = op.InputsAsNumpy()
        x, xs = self.values[ins[0]]
        w = self.const(ins[1]).astype(np.float32)  # OHWI
        b = self.const(ins[2]).astype(np.float32)
        raw = op.CustomOptionsAsNumpy().tobytes()
        assert len(raw) >= 12, raw
        padding, stride_w, stride_h = struct.unpack("<iii", raw[:12])
        cout, kh, kw, cin = w.shape
        assert cin == xs[1]
        H, W = xs[2], xs[3]
        if padding == 1:  # kTfLitePaddingSame
            pth = max(0, kh - (H - 1) % stride_h - 1)
            ptw = max(0, kw - (W - 1) % stride_w - 1)
        elif padding == 2:  # kTfLitePaddingValid
            pth = ptw = 0
        else:
            raise NotImplementedError(f"TransposeConvBias padding {padding}")
        oh = stride_h * (H - 1) + kh - pth
        ow = stride_w * (W - 1) + kw - ptw
        pads = [pth // 2, ptw // 2, pth - pth // 2, ptw - ptw // 2]
        y = self.node("ConvTranspose", [x, self.init(w.transpose(3, 0, 1, 2), "wt"), self.init(b, "bt")],
                      "convT", kernel_shape=[kh, kw], strides=[stride_h, stride_w], pads=pads)
        self.set_out(op, y, [xs[0], cout, oh, ow])

    def avg_pool(self, op):
        o = options(op, tflite.Pool2DOptions)
        x, xs = self.values[op.InputsAsNumpy()[0]]
        kh, kw, sh, sw = o.FilterHeight(), o.FilterWidth(), o.StrideH(), o.StrideW()
        H, W = xs[2], xs[3]
        if o.Padding() == PAD_SAME:
            pt, pb = same_pads(H, kh, sh)
            pl, pr = same_pads(W, kw, sw)
            oh, ow = -(-H // sh), -(-W // sw)
        else:
            pt = pb = pl = pr = 0
            oh, ow = (H - kh) // sh + 1, (W - kw) // sw + 1
        if (kh, kw) == (H, W) and (oh, ow) == (1, 1):
            y = self.node("GlobalAveragePool", [x], "gap")
        else:  # TF average pooling excludes padded cells from the count
            y = self.node("AveragePool", [x], "avgpool", kernel_shape=[kh, kw], strides=[sh, sw],
                          pads=[pt, pl, pb, pr], count_include_pad=0)
        y = self.act(y, o.FusedActivationFunction(), "pool")
        self.set_out(op, y, [xs[0], xs[1], oh, ow])

    def mean(self, op):
        o = options(op, tflite.ReducerOptions)
        ins = op.InputsAsNumpy()
        x, xs = self.values[ins[0]]
        axes = sorted(int(a) % 4 for a in self.const(ins[1]).ravel())
        if axes != [1, 2] or not o.KeepDims():
            raise NotImplementedError(f"MEAN over axes {axes} keep_dims={o.KeepDims()}")
        y = self.node("GlobalAveragePool", [x], "gap")  # spatial mean, NHWC axes 1,2 == NCHW 2,3
        self.set_out(op, y, [xs[0], xs[1], 1, 1])

    def binary(self, op, kind):
        ins = op.InputsAsNumpy()
        cls = tflite.AddOptions if kind == "Add" else tflite.MulOptions
        fa = options(op, cls).FusedActivationFunction() if op.BuiltinOptions() else ACT.NONE
        a, b = self.value(ins[0]), self.value(ins[1])
        y = self.node(kind, [a, b], kind.lower())
        y = self.act(y, fa, kind.lower())
        o = self.tshape(op.OutputsAsNumpy()[0])
        self.set_out(op, y, [o[0], o[3], o[1], o[2]])

    def unary(self, op, kind):
        x, xs = self.values[op.InputsAsNumpy()[0]]
        if kind == "HardSwish" and not self.hardswish_op:
            hs = self.node("HardSigmoid", [x], "hsig", alpha=1.0 / 6.0, beta=0.5)
            y = self.node("Mul", [x, hs], "hswish")
        else:
            y = self.node(kind, [x], kind.lower())
        self.set_out(op, y, xs)

    def resize_bilinear(self, op):
        o = options(op, tflite.ResizeBilinearOptions)
        ins = op.InputsAsNumpy()
        x, xs = self.values[ins[0]]
        size = self.const(ins[1]).astype(np.int64).tolist()  # [new_h, new_w]
        if o.HalfPixelCenters():
            ctm = "half_pixel"
        elif o.AlignCorners():
            ctm = "align_corners"
        else:
            ctm = "asymmetric"
        C = xs[1]
        exact2x = ctm == "half_pixel" and size == [2 * xs[2], 2 * xs[3]]
        if self.resize_as != "resize" and exact2x:
            # exact 2x bilinear, half-pixel centres, edge clamped:
            #   out[2i]   = 0.25*x[i-1] + 0.75*x[i],  out[2i+1] = 0.75*x[i] + 0.25*x[i+1]
            # with x[-1] = x[0], x[n] = x[n-1]  ==  edge padding by 1.
            pads = self.init(np.array([0, 0, 1, 1, 0, 0, 1, 1], np.int64), "pads")
            xp = self.node("Pad", [x, pads], "edgepad", mode="edge")
            if self.resize_as == "convtranspose":
                k1 = np.array([0.25, 0.75, 0.75, 0.25], np.float32)
                w = np.tile(np.outer(k1, k1)[None, None], (C, 1, 1, 1))  # [C,1,4,4]
                y = self.node("ConvTranspose", [xp, self.init(w, "up_w")], "upT", kernel_shape=[4, 4],
                              strides=[2, 2], pads=[3, 3, 3, 3], group=C)
            else:  # "dwconv": 4 phases as a depthwise 3x3 conv with 4 outputs/channel + DepthToSpace
                ph = {0: np.array([0.25, 0.75, 0.0], np.float32), 1: np.array([0.0, 0.75, 0.25], np.float32)}
                w = np.zeros((C * 4, 1, 3, 3), np.float32)
                for c in range(C):
                    for a in (0, 1):
                        for b in (0, 1):
                            w[c * 4 + a * 2 + b, 0] = np.outer(ph[a], ph[b])
                z = self.node("Conv", [xp, self.init(w, "up_w")], "upconv", kernel_shape=[3, 3], group=C)
                y = self.node("DepthToSpace", [z], "d2s", blocksize=2, mode="CRD")
        else:
            sizes = self.init(np.array([xs[0], xs[1], size[0], size[1]], np.int64), "sizes")
            y = self.node("Resize", [x, "", "", sizes], "resize", mode="linear",
                          coordinate_transformation_mode=ctm)
        self.set_out(op, y, [xs[0], xs[1], size[0], size[1]])

    # ---------- driver ----------
    def convert(self):
        g = self.g
        assert g.InputsLength() == 1 and g.OutputsLength() == 1
        ii, oi = g.InputsAsNumpy()[0], g.OutputsAsNumpy()[0]
        n, h, w, c = self.tshape(ii)
        if self.io_layout == "nhwc":
            inp = helper.make_tensor_value_info("input", TensorProto.FLOAT, [n, h, w, c])
            x = self.node("Transpose", ["input"], "to_nchw", perm=[0, 3, 1, 2])
        else:
            inp = helper.make_tensor_value_info("input", TensorProto.FLOAT, [n, c, h, w])
            x = "input"
        self.values[ii] = (x, [n, c, h, w])

        tfl_counts = {}
        for j in range(g.OperatorsLength()):
            op = g.Operators(j)
            oc = self.model.OperatorCodes(op.OpcodeIndex())
            code = max(oc.BuiltinCode(), oc.DeprecatedBuiltinCode())
            opname = BUILTIN_NAMES[code]
            if opname == "CUSTOM":
                opname = oc.CustomCode().decode()
            tfl_counts[opname] = tfl_counts.get(opname, 0) + 1
            if opname == "DEQUANTIZE":
                src = op.InputsAsNumpy()[0]
                self.consts[op.OutputsAsNumpy()[0]] = self.const(src).astype(np.float32)
            elif opname == "CONV_2D":
                self.conv(op, depthwise=False)
            elif opname == "DEPTHWISE_CONV_2D":
                self.conv(op, depthwise=True)
            elif opname == "Convolution2DTransposeBias":
                self.transpose_conv_bias(op)
            elif opname == "AVERAGE_POOL_2D":
                self.avg_pool(op)
            elif opname == "MEAN":
                self.mean(op)
            elif opname == "ADD":
                self.binary(op, "Add")
            elif opname == "MUL":
                self.binary(op, "Mul")
            elif opname == "RELU":
                self.unary(op, "Relu")
            elif opname == "LOGISTIC":
                self.unary(op, "Sigmoid")
            elif opname == "HARD_SWISH":
                self.unary(op, "HardSwish")
            elif opname == "RESIZE_BILINEAR":
                self.resize_bilinear(op)
            else:
                raise NotImplementedError(f"tflite op {opname}")

        y, ys = self.values[oi]
        assert ys[1] == 1, ys
        if self.io_layout == "nhwc":
            shape = [ys[0], ys[2], ys[3], 1]
            # 1 channel: NCHW -> NHWC is a pure reshape
            self.nodes.append(helper.make_node("Reshape", [y, self.init(np.array(shape, np.int64), "oshape")],
                                               ["mask"], name="to_nhwc"))
        else:
            shape = ys
            self.nodes.append(helper.make_node("Identity", [y], ["mask"], name="out"))
        out = helper.make_tensor_value_info("mask", TensorProto.FLOAT, shape)
        graph = helper.make_graph(self.nodes, "selfie_segmentation", [inp], [out], self.inits)
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                                  producer_name="convert_selfie_segmentation.py")
        model.ir_version = 8
        desc = self.model.Description()
        model.doc_string = ("Converted from MediaPipe selfie segmentation tflite (Apache-2.0): "
                            f"{desc.decode() if desc else ''}. input: float32 RGB in [0,1], "
                            f"layout {self.io_layout.upper()}; output: person probability.")
        onnx.checker.check_model(model, full_check=True)
        return model, tfl_counts


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("tflite")
    ap.add_argument("onnx")
    ap.add_argument("--io-layout", choices=["nhwc", "nchw"], default="nhwc")
    ap.add_argument("--hardswish-op", action="store_true",
                    help="emit ONNX HardSwish (opset 14) instead of x*HardSigmoid(x)")
    ap.add_argument("--resize-as", choices=["resize", "convtranspose", "dwconv"], default="convtranspose",
                    help="how to express the exact-2x half-pixel bilinear upsamplings: ONNX Resize, "
                         "or edge Pad + depthwise ConvTranspose, or edge Pad + depthwise Conv + DepthToSpace")
    a = ap.parse_args()
    conv = Converter(a.tflite, a.io_layout, a.hardswish_op, a.resize_as)
    model, tfl_counts = conv.convert()
    onnx.save(model, a.onnx)
    ops = {}
    for nd in model.graph.node:
        ops[nd.op_type] = ops.get(nd.op_type, 0) + 1
    print("tflite ops:", dict(sorted(tfl_counts.items())), file=sys.stderr)
    print("onnx ops:  ", dict(sorted(ops.items())), file=sys.stderr)
    print("wrote", a.onnx, file=sys.stderr)


if __name__ == "__main__":
    main()
