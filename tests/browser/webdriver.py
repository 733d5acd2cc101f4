"""A small W3C WebDriver client over http.client, for headless Chromium through chromedriver.

Only what the review-page tests use: a session, navigation, scripts, element clicks, key and
pointer actions, screenshots and the browser's console log.
"""
import base64
import http.client
import json
import os
import socket
import subprocess
import time


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class WebDriverError(RuntimeError):
    pass


class Browser:
    ELEMENT = "element-6066-11e4-a52e-4f735466cecf"

    def __init__(self, chromium="/usr/bin/chromium", chromedriver="/usr/bin/chromedriver", width=1500, height=1050):
        self.port = _free_port()
        self.driver = subprocess.Popen([chromedriver, "--port=%d" % self.port], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 30
        while True:
            try:
                if self._call("GET", "/status").get("ready"):
                    break
            except OSError:
                pass
            if time.monotonic() > deadline:
                self.driver.kill()
                raise WebDriverError("chromedriver did not start")
            time.sleep(0.1)
        caps = {"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": chromium, "args": [
                "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=%d,%d" % (width, height), "--force-device-scale-factor=1",
                # Lets the tests read canvases that hold file:// plates (toDataURL).
                "--allow-file-access-from-files"]},
            "goog:loggingPrefs": {"browser": "ALL"}}}}
        self.session = self._call("POST", "/session", caps)["sessionId"]

    def _call(self, method, path, body=None):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=120)
        try:
            conn.request(method, path, json.dumps(body) if body is not None else None,
                         {"Content-Type": "application/json"})
            data = json.loads(conn.getresponse().read() or b"{}")
        finally:
            conn.close()
        value = data.get("value")
        if isinstance(value, dict) and "error" in value:
            raise WebDriverError("%s %s: %s: %s" % (method, path, value["error"], value.get("message", "")[:400]))
        return value

    def _s(self, method, path, body=None):
        return self._call(method, "/session/%s%s" % (self.session, path), body)

    def get(self, url):
        self._s("POST", "/url", {"url": url})

    def run(self, script, *args):
        return self._s("POST", "/execute/sync", {"script": script, "args": list(args)})

    def run_async(self, script, *args):
        return self._s("POST", "/execute/async", {"script": script, "args": list(args)})

    def wait(self, script, timeout=30.0):
        deadline = time.monotonic() + timeout
        while True:
            value = self.run(script)
            if value:
                return value
            if time.monotonic() > deadline:
                raise WebDriverError("timed out waiting for: " + script)
            time.sleep(0.05)

    def element(self, css):
        return self._s("POST", "/element", {"using": "css selector", "value": css})[self.ELEMENT]

    def click(self, css):
        self._s("POST", "/element/%s/click" % self.element(css), {})

    def rect(self, css):
        return self._s("GET", "/element/%s/rect" % self.element(css))

    def keys(self, *keys, shift=False):
        """Presses keys (WebDriver key codes, e.g. '\\ue014' for ArrowRight) as a user would."""
        actions = []
        if shift:
            actions.append({"type": "keyDown", "value": "\ue008"})
        for k in keys:
            actions += [{"type": "keyDown", "value": k}, {"type": "keyUp", "value": k}]
        if shift:
            actions.append({"type": "keyUp", "value": "\ue008"})
        self._s("POST", "/actions", {"actions": [{"type": "key", "id": "keyboard", "actions": actions}]})

    def click_at(self, x, y):
        """A mouse click at viewport coordinates."""
        self._s("POST", "/actions", {"actions": [{"type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"},
                                                  "actions": [{"type": "pointerMove", "x": int(x), "y": int(y), "duration": 0},
                                                              {"type": "pointerDown", "button": 0},
                                                              {"type": "pointerUp", "button": 0}]}]})

    def wheel(self, x, y, delta_y):
        self._s("POST", "/actions", {"actions": [{"type": "wheel", "id": "wheel", "actions": [
            {"type": "scroll", "x": int(x), "y": int(y), "deltaX": 0, "deltaY": int(delta_y), "duration": 0}]}]})

    def screenshot(self):
        return base64.b64decode(self._s("GET", "/screenshot"))

    def console(self):
        """Console messages since the last call: [{level, message}]."""
        return self._s("POST", "/se/log", {"type": "browser"})

    def close(self):
        try:
            self._s("DELETE", "")
        except Exception:
            pass
        self.driver.terminate()
        try:
            self.driver.wait(10)
        except subprocess.TimeoutExpired:
            self.driver.kill()


def available(chromium="/usr/bin/chromium", chromedriver="/usr/bin/chromedriver"):
    return os.access(chromium, os.X_OK) and os.access(chromedriver, os.X_OK)
