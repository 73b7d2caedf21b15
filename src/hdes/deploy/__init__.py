"""Deployment: export to ONNX / OpenVINO / TensorRT, INT8, one Predictor over every backend."""
