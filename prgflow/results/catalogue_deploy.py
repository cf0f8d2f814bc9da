"""Deployment entries: speed by runtime, operator profiles, accuracy by runtime, int8 and Edge TPU exports.

Commands as docs/deployment.md (or the result file's header) states them.  Exported graphs go to the
entry's scratch folder, never reused from an earlier run (a graph exported from earlier weights
would measure those).  Quick variants keep the runtimes and the output files and cut the models,
threads, batches and timed rounds.
"""

from __future__ import annotations

from prgflow.results.entry import Command, Entry, prgflow, results
from prgflow.results.registry import register

R = "{out}/docs/results"
QUICK_SPEED = "--threads 1 --batches 1 --repeats 1 --round-s 0.01"
ONNX, OPENVINO, TFLITE = ("onnxruntime",), ("openvino",), ("litert_torch", "ai_edge_litert", "ai_edge_quantizer")
ARCHS = ("vanilla", "resnet", "squeezenet", "mobilenet", "shufflenet")


def speed(name: str, stem: str, models: str, runtimes: str, rest: str, quick_models: str, weights: tuple[str, ...],
          minutes: float, csv: bool = True, extras: tuple[str, ...] = ONNX, note: str = "", quick_rest: str = "",
          host: tuple[str, ...] = ()) -> Entry:
    files = f"--json {R}/{stem}.json" + (f" --csv {R}/{stem}.csv" if csv else "") + f" --markdown {R}/{stem}.md"
    return Entry(
        name=name, kind="benchmark",
        summary=f"pairs/s by runtime, batch and threads: {models}",
        outputs=results(f"{stem}.json", *((f"{stem}.csv",) if csv else ()), f"{stem}.md"),
        steps=(prgflow(f"bench speed --models '{models}' --runtimes {runtimes} {rest} {files}"),),
        quick=(prgflow(f"bench speed --models '{quick_models}' --runtimes {runtimes} {QUICK_SPEED} --baselines orb,fft "
                       f"{quick_rest}{files}"),),
        weights=weights, extras=extras, minutes=minutes, source="docs/deployment.md", note=note, host=host,
    )


def accuracy(model: str, runtimes: str, threads: str, note: str = "", edited: bool = False) -> Entry:
    stem = f"accuracy_runtimes_{model}"
    files = f"--workdir {{work}}/graphs --markdown {R}/{stem}.md" + ("" if edited else f" --json {R}/{stem}.json")
    outputs = results(f"{stem}.md") if edited else results(f"{stem}.json", f"{stem}.md")
    return Entry(
        name=f"accuracy-{model}", kind="benchmark",
        summary=f"frozen-set errors of {model} in each runtime (fp32, bf16, int8) against ONNX Runtime fp32",
        outputs=outputs,
        steps=(prgflow(f"bench accuracy {model} --runtimes {runtimes} --pairs 1000{threads} {files}"),),
        quick=(prgflow(f"bench accuracy {model} --runtimes {runtimes} --pairs 2 --sets gamma1-clean{threads} {files}"),),
        weights=(model,), extras=ONNX + OPENVINO, minutes=12, edited=outputs if edited else (),
        source=f"docs/results/{stem}.md (header), docs/deployment.md", note=note,
    )


def export_capture(name: str, stem: str, models: tuple[str, ...], fmt: str, quick_models: tuple[str, ...],
                   extras: tuple[str, ...], summary: str, weights: tuple[str, ...] = (), suffix: str = "onnx",
                   note: str = "") -> Entry:
    path = f"docs/results/{stem}.txt"

    def step(model: str, quick: bool) -> Command:
        base = model.split()[0].split(":")[0]
        extra = " --calibration-pairs 4 --accuracy-pairs 2" if quick and "int8" in fmt and "--accuracy-pairs" not in fmt else ""
        return prgflow(f"export {model} --format {fmt}{extra} --out {{work}}/{base}.{suffix}", stdout=path, heading=True)

    return Entry(
        name=name, kind="benchmark", summary=summary, outputs=(path,),
        steps=tuple(step(m, False) for m in models), quick=tuple(step(m, True) for m in quick_models),
        weights=weights, extras=extras, minutes=2 * len(models) + (10 if weights else 0), edited=(path,),
        source="docs/deployment.md" + (f", docs/results/{stem}.txt (header)" if weights else ""),
        note=note or "what the commands print, each after a '## prgflow ...' line; the committed file was assembled "
                     "by hand from that output (its own header, progress lines filtered out)",
    )


SMALL_HALF, RESNET_L, VANILLA_L, RESNET_S = "vanilla4-t2s2-small-half", "resnet4-t2s2-large", "vanilla4-t2s2-large", "resnet4-t2s2-small"
PS1_HALF = "vanilla1-ps1-small-half"
TARGETS = f"{SMALL_HALF};vanilla:small:PSx1:half;{RESNET_L};{VANILLA_L}"

register(
    Entry(
        name="speed-all", kind="benchmark",
        summary="every architecture at both sizes: PyTorch and ONNX Runtime, ISA restriction, width/depth sweeps",
        outputs=results("speed.json", "speed.csv", "speed.md", "sweeps.png"),
        steps=(prgflow(f"bench speed --runtimes torch,ort-fp32,ort-int8 --threads 1,0 --batches 1,32 --isa native,avx2,sse4 "
                       f"--baselines orb,fft --sweeps {R}/sweeps.png --json {R}/speed.json --csv {R}/speed.csv "
                       f"--markdown {R}/speed.md"),),
        quick=(prgflow(f"bench speed --archs vanilla --sizes small --runtimes torch,ort-fp32,ort-int8 {QUICK_SPEED} "
                       f"--isa native,avx2 --baselines orb,fft --sweeps {R}/sweeps.png --json {R}/speed.json "
                       f"--csv {R}/speed.csv --markdown {R}/speed.md"),),
        extras=ONNX + ("matplotlib",), minutes=60, source="docs/deployment.md (\"Other measurements\")",
        note="random weights (ARCH:SIZE:Tx2,Sx2): speed only",
    ),
    speed("speed-avx2-pipeline", "speed_avx2_pipeline", TARGETS, "ort-fp32",
          "--threads 1 --batches 1 --repeats 11 --baselines orb,fft --pipeline", SMALL_HALF, (SMALL_HALF, RESNET_L, VANILLA_L),
          10, csv=False, note="--pipeline also flies the circle with the default estimator (the shipped resnet4-t2s2-large+lk)",
          quick_rest="--pipeline --pipeline-duration 1 ", host=("avx2", "!avx512f")),
    speed("speed-avx512-pipeline", "speed_avx512_pipeline", f"{SMALL_HALF};{PS1_HALF};{RESNET_L};{VANILLA_L}",
          "ort-fp32,ort-fp32-nchwc,ort-int8,openvino-fp32,openvino-int8",
          "--threads 1 --batches 1 --repeats 11 --baselines orb,fft --pipeline", SMALL_HALF,
          (SMALL_HALF, PS1_HALF, RESNET_L, VANILLA_L), 15, csv=False, extras=ONNX + OPENVINO,
          note="the real-time issue's host kind: AVX-512F without VNNI or AMX; --pipeline also flies the circle with "
               "the default estimator", quick_rest="--pipeline --pipeline-duration 1 ", host=("avx512f", "!avx512_vnni")),
    speed("speed-targets", "speed_targets_int8warp", TARGETS, "ort-fp32,ort-int8,openvino-bf16,openvino-int8",
          "--threads 1,2 --batches 1 --repeats 11 --baselines orb,fft", SMALL_HALF, (SMALL_HALF, RESNET_L, VANILLA_L), 15,
          extras=ONNX + OPENVINO),
    speed("speed-targets-2", "speed_targets_int8warp_2", f"{SMALL_HALF};{RESNET_L}", "ort-fp32,openvino-bf16",
          "--threads 1,2 --batches 1 --repeats 11 --baselines orb,fft", SMALL_HALF, (SMALL_HALF, RESNET_L), 6,
          extras=ONNX + OPENVINO),
    speed("speed-tflite-int8", "speed_tflite_int8", f"{SMALL_HALF};vanilla:small:PSx1:half;{RESNET_L}",
          "ort-fp32,ort-int8,tflite,tflite-int8", "--threads 1 --batches 1 --repeats 15 --baselines orb,fft", SMALL_HALF,
          (SMALL_HALF, RESNET_L), 15, extras=ONNX + TFLITE),
    speed("speed-half", "speed_half",
          f"vanilla:small:Tx2,Sx2;{SMALL_HALF};resnet:small:Tx2,Sx2:half;squeezenet:small:Tx2,Sx2:half;"
          "mobilenet:small:Tx2,Sx2:half;shufflenet:small:Tx2,Sx2:half;vanilla:small:PSx1;vanilla:small:PSx1:half",
          "ort-fp32,openvino-fp32,openvino-bf16,ort-int8,openvino-int8", "--threads 1 --batches 1 --repeats 15 --baselines orb,fft",
          SMALL_HALF, (SMALL_HALF,), 20, extras=ONNX + OPENVINO),
    speed("speed-half-lean", "speed_half_lean", f"vanilla:small:Tx2,Sx2;{SMALL_HALF};vanilla:small:PSx1:half",
          "ort-fp32,openvino-fp32,openvino-bf16,ort-int8", "--threads 1 --batches 1 --repeats 21 --baselines orb,fft",
          SMALL_HALF, (SMALL_HALF,), 8, extras=ONNX + OPENVINO),
    speed("speed-large-bf16", "speed_large_bf16", f"{RESNET_L};{VANILLA_L}",
          "ort-fp32,ort-int8,openvino-fp32,openvino-bf16,openvino-int8", "--threads 1 --batches 1,32 --repeats 9 --baselines orb,fft",
          VANILLA_L, (RESNET_L, VANILLA_L), 12, extras=ONNX + OPENVINO),
    speed("speed-openvino", "speed_openvino", f"{RESNET_S};vanilla:small:Tx2,Sx2;vanilla:small:PSx1;{VANILLA_L};{RESNET_L}",
          "ort-fp32,ort-int8,openvino-fp32,openvino-int8", "--threads 1,0 --batches 1,32 --baselines orb,fft",
          RESNET_S, (RESNET_S, VANILLA_L, RESNET_L), 20, extras=ONNX + OPENVINO),
    speed("speed-small-quiet", "speed_small_quiet", f"{RESNET_S};vanilla:small:Tx2,Sx2;vanilla:small:PSx1",
          "ort-fp32,openvino-fp32,openvino-int8", "--threads 1 --batches 1 --repeats 15 --baselines orb,fft",
          RESNET_S, (RESNET_S,), 6, csv=False, extras=ONNX + OPENVINO),
    Entry(
        name="profile-half-lean", kind="benchmark",
        summary=f"per-operator time of {SMALL_HALF} in ONNX Runtime and OpenVINO, 1 thread, batch 1",
        outputs=results("profile_half_lean.md"),
        steps=(prgflow(f"bench profile {SMALL_HALF} --runtimes onnxruntime,openvino --threads 1 --batch 1 "
                       f"--workdir {{work}}/graphs --markdown {R}/profile_half_lean.md"),),
        quick=(prgflow(f"bench profile {SMALL_HALF} --runtimes onnxruntime,openvino --threads 1 --batch 1 --runs 3 "
                       f"--workdir {{work}}/graphs --markdown {R}/profile_half_lean.md"),),
        weights=(SMALL_HALF,), extras=ONNX + OPENVINO, minutes=2, source="docs/deployment.md",
    ),
    Entry(
        name="profile-vanilla4-small", kind="benchmark",
        summary="per-operator time of the paper-resolution VanillaNet4 small in ONNX Runtime and OpenVINO",
        outputs=results("profile_vanilla4_small.json", "profile_vanilla4_small.md"),
        steps=(prgflow(f"bench profile vanilla:small:Tx2,Sx2 --runtimes onnxruntime,openvino --runs 300 --workdir {{work}}/graphs "
                       f"--markdown {R}/profile_vanilla4_small.md --json {R}/profile_vanilla4_small.json"),),
        quick=(prgflow(f"bench profile vanilla:small:Tx2,Sx2 --runtimes onnxruntime,openvino --runs 3 --workdir {{work}}/graphs "
                       f"--markdown {R}/profile_vanilla4_small.md --json {R}/profile_vanilla4_small.json"),),
        extras=ONNX + OPENVINO, minutes=2, source="docs/deployment.md", note="random weights: operator times only",
    ),
    accuracy(RESNET_L, "ort-fp32,ort-int8,openvino-bf16,openvino-int8", "", edited=True,
             note="the recorded command wrote no file (--markdown added here, and no --json, as the docs state it)"),
    accuracy(SMALL_HALF, "ort-fp32,openvino-fp32,openvino-bf16,ort-int8,openvino-int8", "",
             note="the recorded command kept its graphs in --workdir runs/bench-acc; here a fresh scratch folder"),
    accuracy("vanilla4-t2s2-large-gamma2", "ort-fp32,openvino-fp32,openvino-bf16,ort-int8,openvino-int8", " --threads 1"),
    accuracy("vanilla4-t2s2-small-half-gamma2", "ort-fp32,openvino-fp32,openvino-bf16,ort-int8,openvino-int8", " --threads 1"),
    export_capture("int8-calibration-resnet4-t2s2-large", "int8_calibration_resnet4-t2s2-large",
                   (RESNET_L, f"{RESNET_L} --calibration-method percentile --float-head"), "onnx-int8",
                   (RESNET_L, f"{RESNET_L} --calibration-method percentile --float-head"), ONNX,
                   "ONNX Runtime int8 accuracy change of the shipped ResNet4 large, default and percentile + float head",
                   weights=(RESNET_L,), suffix="int8.onnx"),
    export_capture(f"tflite-int8-{SMALL_HALF}", f"tflite_int8_{SMALL_HALF}", (SMALL_HALF,), "tflite-int8", (SMALL_HALF,),
                   TFLITE, f"full-int8 TFLite accuracy change of {SMALL_HALF} (LiteRT interpreter)", weights=(SMALL_HALF,),
                   suffix="int8.tflite"),
    export_capture(f"tflite-int8-{RESNET_L}", f"tflite_int8_{RESNET_L}", (RESNET_L,), "tflite-int8", (RESNET_L,),
                   TFLITE, f"full-int8 TFLite accuracy change of {RESNET_L} (LiteRT interpreter)", weights=(RESNET_L,),
                   suffix="int8.tflite"),
    export_capture("edgetpu-onnx", "edgetpu", tuple(f"{a}:small:Tx2,Sx2" for a in ARCHS), "onnx --static-batch 1 --edgetpu",
                   (f"{ARCHS[0]}:small:Tx2,Sx2", f"{ARCHS[-1]}:small:Tx2,Sx2"), ("onnx",),
                   "operators an Edge TPU would not run, ONNX graphs of the five small architectures (random weights)"),
    export_capture("edgetpu-tflite-int8", "edgetpu_tflite_int8", tuple(f"{a}:small:Tx2,Sx2" for a in ARCHS),
                   "tflite-int8 --accuracy-pairs 0 --edgetpu", (f"{ARCHS[0]}:small:Tx2,Sx2",), TFLITE,
                   "operators an Edge TPU would not run, full-int8 TFLite files of the five small architectures",
                   suffix="int8.tflite"),
)
