"""Deployment: ONNX / int8 / TFLite export, a registry of runtimes, the speed benchmark, Edge TPU checks."""
