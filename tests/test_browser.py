"""`hdes serve` in a real browser: Debian's headless chromium driven by selenium, on 127.0.0.1 only."""

import shutil

import cv2
import pytest

pytest.importorskip("fastapi", reason="hdes[serve] is not installed")
pytest.importorskip("selenium", reason="selenium is not installed (pip install '.[test]')")
from colour_model import colour_predictor, person_frame  # noqa: E402

from hdes.serve.app import create_app  # noqa: E402
from hdes.serve.server import serving  # noqa: E402

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    not (CHROMIUM and CHROMEDRIVER),
    reason="chromium and chromium-driver are not installed (apt-get install -y chromium chromium-driver; "
           ".ci/run installs them)")


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1100,900",
                 "--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)  # given paths: no download
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def page(browser):
    with serving(create_app(colour_predictor())) as url:
        browser.get(url)
        yield browser


def wait_for(driver, condition, timeout_s=60):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout_s, poll_frequency=0.2).until(lambda d: condition(d))


def test_upload_an_image_and_read_each_persons_distance(page, tmp_path):
    from selenium.webdriver.common.by import By

    image = tmp_path / "two_people.png"
    rgb = person_frame(people=((10, 40, 2.0), (80, 110, 4.0)))
    cv2.imwrite(str(image), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    wait_for(page, lambda d: "model" in d.find_element(By.ID, "model").text)  # /health answered
    page.find_element(By.ID, "file").send_keys(str(image))
    rows = wait_for(page, lambda d: d.find_elements(By.CSS_SELECTOR, "#people tbody tr"))
    cells = [[cell.text for cell in row.find_elements(By.TAG_NAME, "td")] for row in rows]
    assert [row[1] for row in cells] == ["2.00", "4.00"]  # distance (m), nearest first
    assert page.find_element(By.ID, "annotated").get_attribute("src").startswith("data:image/jpeg;base64,")
    assert "latency:" in page.find_element(By.ID, "latency").text and "ms" in page.find_element(By.ID, "latency").text


def test_a_bad_upload_shows_the_servers_message(page, tmp_path):
    from selenium.webdriver.common.by import By

    fake = tmp_path / "fake.png"
    fake.write_bytes(b"not an image at all")
    page.find_element(By.ID, "file").send_keys(str(fake))
    status = wait_for(page, lambda d: "not an image" in d.find_element(By.ID, "status").text
                      and d.find_element(By.ID, "status"))
    assert status.get_attribute("class") == "error" and "fake.png" in status.text


def test_webcam_frames_stream_over_the_websocket(page):
    from selenium.webdriver.common.by import By

    page.find_element(By.ID, "webcam").click()  # chromium's fake camera
    try:
        wait_for(page, lambda d: d.find_element(By.ID, "fps").text not in ("", "FPS: –"))
    except Exception:
        pytest.fail(f"no FPS after a minute; page status: {page.find_element(By.ID, 'status').text!r}, "
                    f"latency: {page.find_element(By.ID, 'latency').text!r}")
    assert page.find_element(By.ID, "roundtrip").text.startswith("round trip:")
    page.find_element(By.ID, "stop").click()
    wait_for(page, lambda d: d.find_element(By.ID, "status").text == "stopped")
