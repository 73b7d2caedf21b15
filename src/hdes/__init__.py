"""hdes: real-time monocular human depth estimation and segmentation.

    import hdes
    predictor = hdes.Predictor()            # the shipped HDES-Net weights, PyTorch on the CPU
    for person in predictor.people(rgb):    # rgb: (H, W, 3) uint8
        print(person.distance_m, person.bearing_deg)
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    # lazy, so that `import hdes` stays light for the CLI
    if name in ("Predictor", "Prediction"):
        from .deploy import predictor, processing

        return {"Predictor": predictor.Predictor, "Prediction": processing.Prediction}[name]
    raise AttributeError(f"module 'hdes' has no attribute {name!r}")
