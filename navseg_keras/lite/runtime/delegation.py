"""How much of an exported graph XNNPACK takes (the export report's check, no TensorFlow)."""

from navseg_keras.lite.core.quiet import stderr_silenced
from navseg_keras.lite.runtime.backends import litert_interpreter
from navseg_keras.lite.runtime.modelfile import check_tflite_file


def delegation_report(model_path, num_threads=1):
    """How much of the graph XNNPACK takes: ``{"nodes", "delegated", "not_delegated", "partitions"}``.

    LiteRT lists the original nodes followed by one DELEGATE node per partition. A node runs
    outside the delegate when one of its outputs is materialized for a consumer that is not in
    the same partition: a DELEGATE input, a graph output, or a non-delegated node.
    """
    with stderr_silenced():
        interpreter = litert_interpreter(check_tflite_file(model_path), num_threads)
        interpreter.allocate_tensors()
    details = interpreter._get_ops_details()
    delegates = [op for op in details if op["op_name"] == "DELEGATE"]
    nodes = [op for op in details if op["op_name"] != "DELEGATE"]
    delegate_inputs = {int(t) for op in delegates for t in op["inputs"]}
    delegate_outputs = {int(t) for op in delegates for t in op["outputs"]}
    graph_outputs = {int(d["index"]) for d in interpreter.get_output_details()}
    consumers = {}
    for op in nodes:
        for t in op["inputs"]:
            consumers.setdefault(int(t), []).append(op["index"])
    outside = set()
    changed = True
    while changed:
        changed = False
        for op in nodes:
            if op["index"] in outside:
                continue
            for t in map(int, op["outputs"]):
                if t in delegate_outputs:
                    continue
                if t in delegate_inputs or t in graph_outputs or any(c in outside for c in consumers.get(t, [])):
                    outside.add(op["index"])
                    changed = True
                    break
    kinds = sorted({op["op_name"] for op in nodes if op["index"] in outside})
    return {"nodes": len(nodes), "delegated": len(nodes) - len(outside), "not_delegated": len(outside),
            "not_delegated_ops": kinds, "partitions": len(delegates)}
