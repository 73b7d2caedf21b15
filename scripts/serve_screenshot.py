"""The picture of `hdes serve` in the README: the shipped model on a synthetic frame, uploaded in headless
chromium (Debian's chromium + chromium-driver, selenium; on 127.0.0.1 only).

    .venv/bin/hdes data synth --out /tmp/frames --frames 1 --seed 7 --min-people 2 --max-people 3 \
        --width 640 --height 480
    .venv/bin/python scripts/serve_screenshot.py /tmp/frames/rgb/000000.png docs/serve_page.png
"""

import argparse
import io
import shutil
from pathlib import Path

import numpy as np
from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

import hdes
from hdes.perception.perceive import PerceptionConfig
from hdes.serve.app import ServeConfig, create_app
from hdes.serve.server import serving


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("image", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--warn-distance", type=float, default=2.0)
    args = parser.parse_args()
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1360,1300",
                 "--hide-scrollbars"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    app = create_app(hdes.Predictor(), ServeConfig(perception=PerceptionConfig(warn_distance_m=args.warn_distance)))
    try:
        with serving(app) as url:
            driver.get(url)
            WebDriverWait(driver, 60).until(lambda d: "model" in d.find_element(By.ID, "model").text)
            driver.find_element(By.ID, "file").send_keys(str(args.image.resolve()))
            WebDriverWait(driver, 120).until(lambda d: d.find_elements(By.CSS_SELECTOR, "#people tbody tr") and
                                             d.execute_script("return document.getElementById('annotated').complete"))
            picture = Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")
    finally:
        driver.quit()
    ink = np.flatnonzero((np.asarray(picture) < 250).any(axis=(1, 2)))  # rows with content
    picture.crop((0, 0, picture.width, min(picture.height, ink.max() + 24))).save(args.out)
    print(args.out)


if __name__ == "__main__":
    main()
