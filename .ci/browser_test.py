#!/usr/bin/env python3
"""The web page in a real browser: headless Chromium driven over the DevTools protocol.

Given the base URL of a running spall service (this script starts no service), it loads the page, checks that every
form field is labelled, uploads a recording with the keyboard (types the sample rate and presses Enter), waits for
the answer, asserts the verdict shown, the spectrum SVG the service draws (`include=plot`) with a BPFO or BPFI
marker and the severity (the record read as g, ISO group 3) with its zone, and saves full-page screenshots at 1280 px
and 375 px, checking that nothing overflows sideways at 375 px. Then it adds to the service's real answer, inside the browser,
the fields the answer is to carry (severity, verdict, speed and the SVG picture, in the shapes spall's modules
give) and checks the page draws each of them (`browser-1280-extended.png`).

    python3 .ci/browser_test.py --base http://127.0.0.1:8080 --file tests/fixtures/answers/ir007_0_105_0s_2s.npy \
        --rpm 1797 --sample-rate-hz 12000 --expect inner_race --out target/browser

Needs `chromium` (Debian package) and the `websockets` package. Exits non-zero with the reason on any failure.
"""

import argparse
import asyncio
import base64
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

from websockets.asyncio.client import connect

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--remote-debugging-port=0",
]


class Failure(Exception):
    pass


class DevTools:
    """A minimal DevTools protocol client over one browser websocket, with flat sessions."""

    def __init__(self, socket):
        self.socket = socket
        self.next_id = 0
        self.pending = {}
        self.events = []
        self.reader = asyncio.create_task(self._read())

    async def _read(self):
        async for text in self.socket:
            message = json.loads(text)
            if "id" in message and message["id"] in self.pending:
                self.pending.pop(message["id"]).set_result(message)
            elif "method" in message:
                self.events.append(message)

    async def call(self, method, params=None, session=None, timeout=30.0):
        self.next_id += 1
        request = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            request["sessionId"] = session
        future = asyncio.get_running_loop().create_future()
        self.pending[self.next_id] = future
        await self.socket.send(json.dumps(request))
        message = await asyncio.wait_for(future, timeout)
        if "error" in message:
            raise Failure(f"{method}: {message['error']}")
        return message.get("result", {})

    async def wait_event(self, method, session, timeout=30.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for i, event in enumerate(self.events):
                if event["method"] == method and event.get("sessionId") == session:
                    return self.events.pop(i)
            await asyncio.sleep(0.05)
        raise Failure(f"no {method} within {timeout} s")


class Page:
    def __init__(self, tools, session):
        self.tools = tools
        self.session = session

    async def call(self, method, params=None, timeout=30.0):
        return await self.tools.call(method, params, self.session, timeout)

    async def js(self, expression):
        result = await self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in result:
            raise Failure(f"script failed: {expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    async def wait_for(self, expression, what, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = await self.js(expression)
            if value:
                return value
            await asyncio.sleep(0.2)
        raise Failure(f"timed out after {timeout} s waiting for {what}")

    async def set_width(self, width, mobile):
        await self.call("Emulation.setDeviceMetricsOverride",
                        {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": mobile})

    async def key(self, key, code, text=None, vk=None):
        for kind in ("keyDown", "keyUp"):
            params = {"type": kind, "key": key, "code": code}
            if vk:
                params["windowsVirtualKeyCode"] = vk
            if text and kind == "keyDown":
                params["text"] = text
            await self.call("Input.dispatchKeyEvent", params)

    async def screenshot(self, path):
        metrics = await self.call("Page.getLayoutMetrics")
        size = metrics["cssContentSize"]
        shot = await self.call("Page.captureScreenshot", {
            "format": "png", "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1},
        }, timeout=60.0)
        path.write_bytes(base64.b64decode(shot["data"]))
        print(f"browser_test: screenshot {path} ({int(size['width'])} x {int(size['height'])} css px)")


def start_chromium(profile):
    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    if not binary:
        raise Failure("chromium is not installed (Debian package chromium)")
    process = subprocess.Popen([binary, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line and process.poll() is not None:
            raise Failure(f"chromium exited with {process.returncode} before it listened")
        match = re.search(r"DevTools listening on (ws://\S+)", line)
        if match:
            # Keep reading what chromium writes, or a full pipe would stall it.
            threading.Thread(target=lambda: [None for _ in process.stderr], daemon=True).start()
            return process, match.group(1)
    process.kill()
    raise Failure("chromium did not print its DevTools address within 30 s")


async def run(args, page):
    base = args.base.rstrip("/")
    await page.set_width(1280, False)
    await page.call("Page.navigate", {"url": f"{base}/"})
    await page.tools.wait_event("Page.loadEventFired", page.session)
    await page.wait_for("document.querySelector('#model option') && document.querySelector('#model').value",
                        "the model list", 30)
    unlabelled = await page.js(
        "[...document.querySelectorAll('input, select')].filter(e => !e.closest('[hidden]') && e.labels.length === 0)"
        ".map(e => e.id || e.name)")
    if unlabelled:
        raise Failure(f"form fields without a label: {unlabelled}")

    document = await page.call("DOM.getDocument")
    node = await page.call("DOM.querySelector", {"nodeId": document["root"]["nodeId"], "selector": "#files"})
    await page.call("DOM.setFileInputFiles", {"nodeId": node["nodeId"], "files": [str(Path(args.file).resolve())]})
    await page.wait_for("document.querySelectorAll('#file-list li').length === 1", "the chosen file listed", 10)
    await page.js(f"document.getElementById('rpm').value = {json.dumps(f'{args.rpm:g}')}")
    # The severity fields appear once the page has read the service's description; the record is in g.
    await page.wait_for("!document.getElementById('severity-fields').hidden", "the severity fields", 10)
    await page.js("document.getElementById('units').value = 'g'; document.getElementById('iso-group').value = '3'")
    # The keyboard path: focus the sample rate field, type it, press Enter to submit the form.
    await page.js("document.getElementById('rate').focus()")
    await page.call("Input.insertText", {"text": f"{args.sample_rate_hz:g}"})
    await page.key("Enter", "Enter", text="\r", vk=13)

    outcome = await page.wait_for(
        "(() => { const e = document.getElementById('form-error');"
        " if (!e.hidden) return 'error: ' + e.textContent;"
        " return document.querySelector('#results .card') ? 'done' : null; })()",
        "the diagnosis", args.timeout_s)
    if outcome != "done":
        raise Failure(f"the page shows an error: {outcome}")
    card = await page.js(
        "(() => { const c = document.querySelector('#results .card');"
        " const b = c.querySelector('.verdict'); const e = c.querySelector('.error');"
        " return { label: b && b.dataset.label, text: b && b.textContent, error: e && e.textContent,"
        " lines: c.querySelectorAll('tr[data-line]').length,"
        " severity: (c.querySelector('p.severity') || {}).textContent || '',"
        " svgMarkers: [...c.querySelectorAll('figure.spectrum svg [data-line]')].map(m => m.dataset.line) }; })()")
    if card["error"]:
        raise Failure(f"the file's card shows the API's error: {card['error']}")
    if card["label"] != args.expect:
        raise Failure(f"the page shows label {card['label']!r} ({card['text']!r}), expected {args.expect!r}")
    expected_text = args.expect.replace("_", " ")
    if expected_text not in (card["text"] or ""):
        raise Failure(f"the verdict reads {card['text']!r}, which does not say {expected_text!r}")
    if card["lines"] < 3:
        raise Failure(f"the line evidence table has {card['lines']} rows")
    print(f"browser_test: verdict shown: {card['text']!r} ({card['label']}), {card['lines']} line rows")
    if not {"bpfo", "bpfi"} & set(card["svgMarkers"]):
        raise Failure(f"the card's spectrum SVG has no BPFO/BPFI marker: {card['svgMarkers']}")
    print(f"browser_test: spectrum SVG with markers {sorted(set(card['svgMarkers']))}")
    if "mm/s" not in card["severity"] or "zone" not in card["severity"]:
        raise Failure(f"the card shows no severity with its zone: {card['severity']!r}")
    print(f"browser_test: severity shown: {card['severity']!r}")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    await page.screenshot(out / "browser-1280.png")
    await page.set_width(375, True)
    await asyncio.sleep(0.5)
    overflow = await page.js("document.documentElement.scrollWidth")
    if overflow > 375:
        raise Failure(f"at 375 px the page is {overflow} px wide: something overflows sideways")
    await page.screenshot(out / "browser-375.png")
    await page.set_width(1280, False)
    await extended_answer(args, page, out)


# Fields the answer is to carry once the service sends them (issue 13), in the shapes `spall::severity` and
# `spall::plot` give, added in the browser to the service's real answer to check the page draws them.
EXTENDED_FIELDS = {
    "severity": {
        "velocity_rms_mm_s": 2.1, "band_hz": [10.0, 1000.0], "acceleration_rms": 0.29, "acceleration_peak": 1.57,
        "unit": "g", "zone": "B", "zone_limits_mm_s": [1.4, 2.8, 4.5], "iso_group": 3,
        "iso_group_description": "ISO 20816-3 group 2 (15-300 kW), rigid support",
        "note": "ISO 20816-3 zone limits apply to broadband r.m.s. velocity measured on the bearing housings",
    },
    "verdict": {"label": "inner_race", "summary": "inner race fault", "evidence": "BPFI 35x its background"},
    "speed": {"shaft_speed_rpm": 1797.0, "source": "request"},
}


async def extended_answer(args, page, out):
    """The service's answer with the extended fields added in the browser: the card draws each of them."""
    svg = (Path(__file__).resolve().parent.parent / "tests/fixtures/plot/ir007_0_105_0s_2s.svg").read_text()
    await page.call("Fetch.enable", {"patterns": [{"urlPattern": "*/v1/diagnose/files*", "requestStage": "Response"}]})

    async def extend_one():
        paused = await page.tools.wait_event("Fetch.requestPaused", page.session, timeout=args.timeout_s)
        request_id = paused["params"]["requestId"]
        body = await page.call("Fetch.getResponseBody", {"requestId": request_id})
        raw = base64.b64decode(body["body"]) if body.get("base64Encoded") else body["body"].encode()
        answer = json.loads(raw)
        for entry in answer["results"]:
            if entry.get("diagnosis"):
                entry["diagnosis"].update(EXTENDED_FIELDS)
                entry["diagnosis"]["plot"] = svg
        await page.call("Fetch.fulfillRequest", {
            "requestId": request_id, "responseCode": 200,
            "responseHeaders": [{"name": "content-type", "value": "application/json"}],
            "body": base64.b64encode(json.dumps(answer).encode()).decode(),
        })

    handler = asyncio.create_task(extend_one())
    await page.js("document.getElementById('results').replaceChildren(); document.getElementById('submit').click()")
    await handler
    try:
        await page.wait_for("!!document.querySelector('#results .card figure.spectrum svg')", "the extended card", 30)
    except Failure:
        state = await page.js(
            "JSON.stringify({status: document.getElementById('status').textContent,"
            " error: document.getElementById('form-error').textContent,"
            " figure: (document.querySelector('#results .card figure.spectrum') || {}).textContent})")
        raise Failure(f"the extended card has no SVG; the page shows {state}")
    drawn = await page.js(
        "(() => { const c = document.querySelector('#results .card');"
        " return { zone: (c.querySelector('.zone') || {}).textContent,"
        " velocity: (c.querySelector('.severity .big') || {}).textContent,"
        " markers: [...c.querySelectorAll('figure.spectrum svg [data-line]')].map(m => m.dataset.line),"
        " scripts: c.querySelectorAll('figure.spectrum script').length,"
        " text: c.textContent }; })()")
    await page.call("Fetch.disable")
    if drawn["zone"] != "zone B" or not (drawn["velocity"] or "").startswith("2.1 mm/s"):
        raise Failure(f"the severity is not drawn as expected: zone {drawn['zone']!r}, velocity {drawn['velocity']!r}")
    if not {"bpfo", "bpfi"} <= set(drawn["markers"]):
        raise Failure(f"the card's SVG lacks the BPFO/BPFI markers: {drawn['markers']}")
    for expected in ["inner race fault", "BPFI 35x its background", "shaft speed rpm", "request"]:
        if expected not in drawn["text"]:
            raise Failure(f"the extended card does not show {expected!r}")
    print(f"browser_test: extended answer drawn: {drawn['zone']}, {drawn['velocity']}, "
          f"{len(drawn['markers'])} SVG markers")
    await page.screenshot(out / "browser-1280-extended.png")


async def main_async(args):
    profile = tempfile.mkdtemp(prefix="spall-chromium-")
    process = None
    try:
        process, address = start_chromium(profile)
        async with connect(address, max_size=None, open_timeout=30) as socket:
            tools = DevTools(socket)
            target = await tools.call("Target.createTarget", {"url": "about:blank"})
            attached = await tools.call("Target.attachToTarget", {"targetId": target["targetId"], "flatten": True})
            page = Page(tools, attached["sessionId"])
            for domain in ("Page", "Runtime", "DOM"):
                await page.call(f"{domain}.enable")
            try:
                await run(args, page)
            finally:
                await tools.call("Browser.close")
                tools.reader.cancel()
    finally:
        if process is not None:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        shutil.rmtree(profile, ignore_errors=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=os.environ.get("SPALL_BASE_URL"), help="the running service, http://host:port")
    parser.add_argument("--file", required=True, help="a recording to upload")
    parser.add_argument("--rpm", type=float, required=True)
    parser.add_argument("--sample-rate-hz", type=float, required=True)
    parser.add_argument("--expect", required=True, help="the label the page must show, e.g. inner_race")
    parser.add_argument("--out", default="target/browser", help="folder for the screenshots")
    parser.add_argument("--timeout-s", type=float, default=120.0)
    args = parser.parse_args()
    if not args.base:
        parser.error("give --base or SPALL_BASE_URL")
    try:
        asyncio.run(main_async(args))
    except Failure as failure:
        print(f"browser_test: FAILED: {failure}", file=sys.stderr)
        sys.exit(1)
    print("browser_test: 1 passed, 0 failed")


if __name__ == "__main__":
    main()
