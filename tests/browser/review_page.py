"""Opens a graspsim review page in headless Chromium through WebDriver, uses it as a person
would (a filter, a sort, the ground-truth toggle), and prints what it saw as one JSON object.

usage: review_page.py PAGE SCREENSHOT CHROMIUM CHROMEDRIVER
"""
import json
import os
import sys

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select, WebDriverWait


def main():
    page, screenshot, chromium, chromedriver = sys.argv[1:5]
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1280,800"]:
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(chromedriver), options=opts)
    try:
        driver.get("file://" + os.path.abspath(page))
        WebDriverWait(driver, 30).until(
            lambda d: d.execute_script("return document.body.dataset.ready") == "true")
        cards = driver.find_elements(By.CSS_SELECTOR, "#cards article.card")

        def visible():
            return [c.get_attribute("data-scene") for c in cards if c.is_displayed()]

        out = {"cards": len(cards), "visible": len(visible())}
        outcome = Select(driver.find_element(By.ID, "f-outcome"))
        outcome.select_by_value("not-held")
        out["not_held"] = visible()
        out["shown_text"] = driver.find_element(By.ID, "shown").text
        outcome.select_by_value("")
        out["visible_after_reset"] = len(visible())
        Select(driver.find_element(By.ID, "f-sort")).select_by_value("outcome")
        first = driver.find_element(By.CSS_SELECTOR, "#cards article.card")
        out["first_after_sort"] = first.get_attribute("data-outcome")
        gt = driver.find_elements(By.CSS_SELECTOR, "polygon.gt")
        out["gt_polygons"] = len(gt)
        if gt:
            out["gt_shown"] = gt[0].is_displayed()
            driver.find_element(By.ID, "f-gt").click()
            out["gt_shown_after_toggle"] = gt[0].is_displayed()
        out["regressions"] = [e.get_attribute("data-scene") for e in
                              driver.find_elements(By.CSS_SELECTOR, "#baseline .regression")]
        change = driver.find_elements(By.CSS_SELECTOR, "#baseline .change")
        out["change"] = float(change[0].get_attribute("data-change")) if change else None
        out["strips_loaded"] = driver.execute_script(
            "return Array.from(document.querySelectorAll('img')).filter("
            "i => i.complete && i.naturalWidth > 0).length")
        driver.execute_script("window.scrollTo(0, 0)")
        driver.save_screenshot(screenshot)
        # Filters from the address: a known one applies, an unknown choice is said, not dropped.
        for fragment, key in [("outcome=not-held", "linked"), ("outcome=bogus&colour=red", "bogus")]:
            driver.get("about:blank")
            driver.get("file://" + os.path.abspath(page) + "#" + fragment)
            WebDriverWait(driver, 30).until(
                lambda d: d.execute_script("return document.body.dataset.ready") == "true")
            cards = driver.find_elements(By.CSS_SELECTOR, "#cards article.card")
            notice = driver.find_element(By.ID, "notice")
            out[key] = {"visible": len(visible()),
                        "notice": notice.text if notice.is_displayed() else None}
        print(json.dumps(out))
    finally:
        driver.quit()


if __name__ == "__main__":
    main()
