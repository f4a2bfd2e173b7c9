"""What stays on screen whatever the camera does: the scale bar over the canvas and the timeline, which is
the Frame slider of the panel painted with every frame's state; and the page's own layout and keys.

viser 1.1.1 draws every scene object in world space, so both are panel HTML: the scale bar a
`position: fixed` box over the canvas (it lets clicks through), re-measured whenever the camera moves;
the timeline a stylesheet that paints the Frame slider's track, so a click on the strip is a click on the
slider and the current frame is its thumb, with a readout of the frame under the pointer.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

import numpy as np

from app.logic.palette import SCALE_BAR, STRIP

# The panel's own layout: every tab on one row at 1366 px (their names without icons, closer together),
# and the frame line and the legend of a fixed height, so the buttons below do not move between frames.
PAGE_STYLE = ("<style>[role=tab]>div:first-child{display:none !important}"
              "[role=tab]{padding-left:0.45em !important;padding-right:0.45em !important}"
              ".dante-frame-info{height:2.8em;overflow:hidden;font-size:14px;line-height:1.4em;padding:0 10px}"
              ".dante-legend{height:4.6em;overflow-y:auto;padding:0 10px}"
              ".dante-fixes{height:1.35em;line-height:1.35em;overflow:hidden;white-space:nowrap;text-overflow:ellipsis;"
              "font-size:13px;padding:0 10px}</style>")
# The page's canvas, set up in the page's head (app/page/guard.py puts this first there) before viser makes
# its WebGL context:
# - software GL (SwiftShader, llvmpipe: machines without a GPU) draws it without multisampling, which such a
#   browser pays for at every render (RESULTS.md, "The page's speed"); a GPU keeps antialiasing;
# - each render of the scene is noted (its start: three.js clears the canvas first), so that the page says a
#   frame was drawn only once a render that began after the frame reached the page has ended (PAGE_SCRIPT).
CANVAS_SCRIPT = b"""<script>(() => {
  const getContext = HTMLCanvasElement.prototype.getContext;
  let software = null;
  window.danteRenderStart = -1;
  function isSoftware() {
    if (software !== null) return software;
    software = false;
    try {
      const probe = getContext.call(document.createElement('canvas'), 'webgl');
      const info = probe && probe.getExtension('WEBGL_debug_renderer_info');
      const renderer = info ? String(probe.getParameter(info.UNMASKED_RENDERER_WEBGL)) : '';
      software = /swiftshader|llvmpipe|softpipe|software/i.test(renderer);
      const lose = probe && probe.getExtension('WEBGL_lose_context');
      if (lose) lose.loseContext();
    } catch (e) {}
    window.danteSoftwareGL = software;
    return software;
  }
  HTMLCanvasElement.prototype.getContext = function (kind, options) {
    const webgl = kind === 'webgl2' || kind === 'webgl';
    if (webgl && isSoftware()) options = Object.assign({}, options, {antialias: false});
    const context = getContext.call(this, kind, options);
    if (webgl && context && !context.danteClear) {
      context.danteClear = context.clear;
      context.clear = function (mask) {
        if (this.getParameter(this.FRAMEBUFFER_BINDING) === null) window.danteRenderStart = performance.now();
        return this.danteClear(mask); };
    }
    return context;
  };
})();</script>"""
# The page's two habits viser has no setting for, run once per page:
# - Enter in a text or number box (the Frame box above all) ends the typing: the box lets go of the focus,
#   so the next key is a shortcut again; a clicked button or panel tab lets go of it too (else Enter would
#   press that button again instead of accepting): at once, as the browser may hand a key that follows
#   the click to the page before any timer runs, and once more after the click's own handlers ran;
# - the timeline reads out the frame under the pointer (a bin of frames in long sequences): its number, its
#   state and the model's certainty (from the data PanelTimeline keeps beside its stylesheet, per bin), in
#   the window whatever the pointer's side; the wheel over it zooms about that frame, shift+wheel pans,
#   shift+drag zooms to the frames dragged over, a double click shows them all (reported to the server,
#   which sets the slider's span: app/logic/timeline.py);
# - it tells the server (app/page/guard.py's REPORT_PATH) when it drew each frame and when a stop key or button
#   was pressed, on its own clock, so accept and play accepts only what the page showed long enough.
PAGE_SCRIPT = """if (!window.danteHabits) { window.danteHabits = 1;
document.addEventListener('keydown', function (e) { var t = e.target;
  if (e.key === 'Enter' && t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA'))
    setTimeout(function () { t.blur(); }, 0); }, true);
document.addEventListener('click', function (e) {
  var t = e.target && e.target.closest && e.target.closest('button, [role=tab]');
  if (t) { t.blur(); setTimeout(function () { t.blur(); }, 0); } }, true);
var token = new window.URL(location.href).searchParams.get('token'), tabKey = sessionStorage.getItem('dante-tab');
function report(kind, frame, at) { if (!token || !tabKey) return;
  fetch('/dante/report?token=' + encodeURIComponent(token) + '&tab=' + tabKey + '&kind=' + kind + '&frame='
        + frame + '&at=' + (at === undefined ? performance.now().toFixed(1) : at), {cache: 'no-store'})
    .catch(function () {}); }
var lastFrame = null, waiting = null;  // waiting: [frame, when it reached the page]
function drawnYet() {  // after a frame's tasks: a render that began once the frame was here has ended
  if (waiting && window.danteRenderStart > waiting[1]) { report('drawn', waiting[0]); waiting = null; } }
(function watch() { var node = document.querySelector('.dante-frame-info b');
  var m = node && node.textContent.match(/^Frame (\\d+) \\//);
  if (m && m[1] !== lastFrame) { lastFrame = m[1]; waiting = [+m[1], performance.now()]; }
  if (waiting) setTimeout(drawnYet, 0);
  requestAnimationFrame(watch); })();
document.addEventListener('keydown', function (e) { var t = e.target;
  if (t && (t.tagName === 'INPUT' || t.tagName === 'TEXTAREA')) return;
  if (e.key === 'p' || e.key === 'P' || e.key === 'Escape') report('stop', 0); }, true);
document.addEventListener('pointerdown', function (e) {
  var b = e.target && e.target.closest && e.target.closest('button');
  if (b && /^Stop/.test(b.textContent.trim())) report('stop', 0); }, true);
var tip = document.createElement('div'); tip.className = 'dante-timeline-readout';
tip.style.cssText = 'position:fixed;z-index:300;pointer-events:none;display:none;padding:2px 6px;'
  + 'font:12px sans-serif;background:rgba(20,20,20,0.85);color:white;border-radius:3px;white-space:nowrap';
document.body.appendChild(tip);
var says = {u: 'not reviewed', c: 'carried forward', r: 'reviewed', d: 'the shown layer disagrees'};
function timeline() { var data = document.querySelector('.dante-timeline-data');
  var track = data && document.getElementById(data.dataset.slider);
  track = track && track.querySelector('.mantine-Slider-track');
  return track ? {data: data, box: track.getBoundingClientRect()} : null; }
function over(t, e) { return t && e.clientX >= t.box.left && e.clientX <= t.box.right && e.clientY >= t.box.top - 4
  && e.clientY <= t.box.bottom + 4; }
function frameAt(t, x) { var n = +t.data.dataset.frames, first = +t.data.dataset.first;
  return first + Math.max(0, Math.min(n - 1, Math.floor((x - t.box.left) / t.box.width * n))); }
document.addEventListener('mousemove', function (e) {
  var t = timeline();
  if (!over(t, e)) { tip.style.display = 'none'; return; }
  var data = t.data, box = t.box, bins = data.dataset.states.length, n = +data.dataset.frames;
  var k = Math.min(bins - 1, Math.floor((e.clientX - box.left) / box.width * bins)), base = +data.dataset.first;
  var first = base + Math.floor(k * n / bins), last = Math.max(base + Math.floor((k + 1) * n / bins) - 1, first);
  var uncertainty = data.dataset.uncertainty.charAt(k);
  tip.textContent = (first === last ? 'Frame ' + first : 'Frames ' + first + '\u2013' + last) + ' \u00b7 '
    + says[data.dataset.states.charAt(k)]
    + (uncertainty && uncertainty !== '-'
       ? ' \u00b7 model certainty ' + Math.round(100 - 100 * (+uncertainty) / 9) + '%' : '');
  tip.style.display = 'block';  // inside the window, whatever the pointer's side
  var left = Math.min(e.clientX + 12, window.innerWidth - tip.offsetWidth - 4);
  tip.style.left = Math.max(4, left) + 'px'; tip.style.top = Math.max(4, box.top - 26) + 'px'; });
var lastWheel = 0;
document.addEventListener('wheel', function (e) {  // zoom about the frame under the pointer; shift: pan
  var t = timeline();
  if (!over(t, e)) return;
  e.preventDefault();
  if (performance.now() - lastWheel < 80) return;  // a trackpad's burst: one step
  lastWheel = performance.now();
  var n = +t.data.dataset.frames, sideways = e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY);
  var delta = sideways ? (e.deltaX || e.deltaY) : e.deltaY;
  if (sideways) report('pan', (delta > 0 ? 1 : -1) * Math.max(1, Math.round(n / 5)), 0);
  else report('zoom', frameAt(t, e.clientX), (delta < 0 ? 1 : -1) * Math.round(t.box.width)); },
  {passive: false, capture: true});
var dragFrom = null;
document.addEventListener('pointerdown', function (e) {  // shift+drag: zoom to the frames dragged over
  var t = timeline();
  if (!e.shiftKey || !over(t, e)) return;
  e.preventDefault(); e.stopPropagation(); dragFrom = frameAt(t, e.clientX); }, true);
document.addEventListener('pointerup', function (e) {
  if (dragFrom === null) return;
  var t = timeline(), to = t ? frameAt(t, e.clientX) : dragFrom;
  e.preventDefault(); e.stopPropagation();
  if (to !== dragFrom) report('span', dragFrom, to);
  dragFrom = null; }, true);
['mousedown', 'mousemove', 'mouseup', 'click'].forEach(function (type) {  // the slider's own (mouse) events: not
  document.addEventListener(type, function (e) {                           // while shift+dragging a span
    if (dragFrom !== null || (type === 'mousedown' && e.shiftKey && over(timeline(), e))) {
      e.preventDefault(); e.stopPropagation(); } }, true); });
document.addEventListener('dblclick', function (e) { if (over(timeline(), e)) report('whole', 0, 0); }, true); }"""
# viser runs no script of its own here: an image that cannot load runs this one once.
PAGE_HTML = PAGE_STYLE + f'<img alt="" src="data:," style="display:none" onerror="{html.escape(PAGE_SCRIPT)}">'
STATE_LETTERS = {"unreviewed": "u", "carried": "c", "reviewed": "r", "disagrees": "d"}

NICE_LENGTHS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)  # metres the scale bar may show
BAR_PIXELS = (50, 160)  # the bar's on-screen length stays within these


def pixels_per_metre(position, look_at, fov: float, image_height: int) -> float:
    """Screen pixels per metre of floor at the camera's look-at point (exact for the top-down view)."""
    distance = float(np.linalg.norm(np.asarray(position, float) - np.asarray(look_at, float)))
    return image_height / (2.0 * max(distance, 1e-6) * np.tan(fov / 2.0))


def bar_length(px_per_m: float) -> float:
    """The round length in metres whose bar is closest to 100 px within BAR_PIXELS."""
    fitting = [m for m in NICE_LENGTHS if BAR_PIXELS[0] <= m * px_per_m <= BAR_PIXELS[1]]
    candidates = fitting or list(NICE_LENGTHS)
    return min(candidates, key=lambda m: abs(np.log(m * px_per_m / 100.0)))


def length_text(metres: float) -> str:
    return f"{metres * 100:.0f} cm" if metres < 1 else f"{metres:g} m"


def scale_bar_html(px_per_m: float) -> str:
    """A bar of a round length in the lower left of the canvas (right of viser's axes gizmo)."""
    metres = bar_length(px_per_m)
    width = max(int(round(metres * px_per_m)), 1)
    colour = "rgb({},{},{})".format(*SCALE_BAR)
    return (f'<div class="dante-scale-bar" data-metres="{metres:g}" style="position:fixed;left:90px;bottom:22px;'
            'z-index:2;pointer-events:none;font:12px sans-serif;color:' + colour + ';text-align:center">'
            f'<div>{length_text(metres)}</div>'
            f'<div class="dante-scale-bar-line" style="width:{width}px;height:8px;box-sizing:border-box;'
            f'border:2px solid {colour};border-top:none"></div></div>')


class ScaleBar:
    """The scale bar of one tab, redrawn whenever that tab's camera moves."""

    def __init__(self, client) -> None:
        self.gui_scale_bar = client.gui.add_html("")
        self.drawn = ""
        client.camera.on_update(lambda camera: self.draw(camera))

    def draw(self, camera) -> None:
        height = getattr(camera, "image_height", None) or 768
        content = scale_bar_html(pixels_per_metre(camera.position, camera.look_at, camera.fov, height))
        if content != self.drawn:
            self.drawn = self.gui_scale_bar.content = content


def binned(states: Sequence[str], uncertainty: Sequence[float] | None, bins: int) -> list[tuple[str, float | None]]:
    """Per bin of frames: its most urgent state (disagrees, unreviewed, carried, reviewed) and the model's
    largest uncertainty there (None until known)."""
    rank = {"disagrees": 3, "unreviewed": 2, "carried": 1, "reviewed": 0}
    n, out = len(states), []
    for b in range(bins):
        lo = b * n // bins
        hi = max((b + 1) * n // bins, lo + 1)
        most = max(uncertainty[lo:hi]) if uncertainty is not None else None
        out.append((max(states[lo:hi], key=rank.__getitem__), most))
    return out


def strip_colours(states: Sequence[str], uncertainty: Sequence[float] | None, bins: int) -> list[tuple[int, int, int]]:
    """One colour per bin of frames: its state's, unreviewed darker where the model is less sure."""
    out = []
    for state, most_uncertain in binned(states, uncertainty, bins):
        colour = np.array(STRIP[state], float)
        if state == "unreviewed" and most_uncertain is not None:
            colour *= 1.0 - 0.45 * most_uncertain
        out.append((int(colour[0]), int(colour[1]), int(colour[2])))
    return out


def gradient(colours: Sequence[tuple[int, int, int]]) -> str:
    """A left-to-right CSS gradient with hard stops: runs of one colour become one stop pair."""
    stops, n, start = [], len(colours), 0
    for k in range(1, n + 1):
        if k == n or colours[k] != colours[start]:
            rgb = "rgb({},{},{})".format(*colours[start])
            stops.append(f"{rgb} {100 * start / n:.3f}% {100 * k / n:.3f}%")
            start = k
    return f"linear-gradient(to right, {', '.join(stops)})"


class PanelTimeline:
    """The Frame slider as the timeline: its track shows each frame's state (STRIP's colours), a picked
    range as a blue band above them, the frame numbers as its marks; its thumb is the current frame."""

    MOST_BINS = 600

    def __init__(self, gui, slider) -> None:
        self.slider = slider
        self.bins = 0
        self.gui_style = gui.add_html("")
        self.drawn = ""
        self.inputs: tuple = ()

    def draw(self, states: Sequence[str], uncertainty: Sequence[float] | None = None,
             picked: tuple[int, int] | None = None, span: tuple[int, int] | None = None) -> None:
        """Paint frames span[0]..span[1] (0-based, inclusive; default all) of `states`, with the picked
        range (clipped to the span) as a band above them."""
        if not states:
            return
        first, last = span if span is not None else (0, len(states) - 1)
        inputs = (id(states), id(uncertainty), picked, first, last)  # the answers are kept until they change
        if inputs == self.inputs:
            return
        self.inputs = inputs
        states = list(states[first:last + 1])
        uncertainty = list(uncertainty[first:last + 1]) if uncertainty is not None else None
        n = len(states)
        bins = min(n, self.MOST_BINS)
        layers = [gradient(strip_colours(states, uncertainty, bins))]
        if picked is not None and picked[1] >= first and picked[0] <= last:
            a = 100 * (max(picked[0], first) - first) / n
            b = 100 * (min(picked[1], last) + 1 - first) / n
            layers.insert(0, f"linear-gradient(to right, transparent {a:.3f}%, rgb(25,110,220) {a:.3f}% {b:.3f}%, "
                             f"transparent {b:.3f}%)")
        sizes = ", ".join(["100% 4px"] * (len(layers) - 1) + ["100% 100%"])
        slider = f'[id="{self.slider._impl.uuid}"]'  # viser renders the slider with its uuid as id
        css = (f"{slider} .mantine-Slider-track{{height:14px;background:{', '.join(layers)};"
               f"background-size:{sizes};background-repeat:no-repeat}}"
               f"{slider} .mantine-Slider-track::before{{background:transparent}}"
               f"{slider} .mantine-Slider-bar{{background:transparent}}"
               f"{slider} .mantine-Slider-mark{{display:none}}"
               f"{slider} .mantine-Slider-label{{display:none}}"  # the readout (PAGE_SCRIPT) says the frame
               f"{slider} .mantine-Slider-markLabel{{margin-top:8px}}"
               f"{slider} .mantine-Slider-thumb{{height:20px !important;width:4px !important;"
               f"background:rgb{STRIP['current']} !important;border:1px solid white}}")
        per_bin = binned(states, uncertainty, bins)  # what the readout says, a letter and a digit per bin
        letters = "".join(STATE_LETTERS[state] for state, _ in per_bin)
        uncertainties = "".join("-" if d is None else str(round(9 * d)) for _, d in per_bin)
        content = (f'<style data-dante-timeline="{n}">{css}</style><div class="dante-timeline-data" hidden '
                   f'data-slider="{self.slider._impl.uuid}" data-first="{first + 1}" data-frames="{n}" '
                   f'data-states="{letters}" data-uncertainty="{uncertainties}"></div>')
        if content != self.drawn:
            self.drawn = self.gui_style.content = content
