"""hdes: real-time monocular human depth estimation and segmentation.

    import hdes
    predictor = hdes.Predictor()                        # the shipped HDES-Net weights, PyTorch on the CPU
    for person in hdes.detect_people(predictor, rgb):   # rgb: (H, W, 3) uint8
        print(person.distance_m, person.bearing_deg)
    perception = hdes.Perception(predictor)             # over frames: track ids, fused distances
    people = perception(rgb, timestamp_s).people
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    # lazy, so that `import hdes` stays light for the CLI
    if name in ("Predictor", "Prediction"):
        from .deploy import predictor, processing

        return {"Predictor": predictor.Predictor, "Prediction": processing.Prediction}[name]
    if name in ("Perception", "PerceptionConfig", "detect_people"):
        from .perception import people, perceive

        return {"Perception": perceive.Perception, "PerceptionConfig": perceive.PerceptionConfig,
                "detect_people": people.detect_people}[name]
    raise AttributeError(f"module 'hdes' has no attribute {name!r}")
