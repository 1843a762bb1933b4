"use strict";
// The spall page: choose a model, drop recordings, send them to POST /v1/diagnose/files, and show each answer.
// Every text from the service goes into the page through textContent; the only markup taken from the service is
// its SVG picture, parsed as XML and stripped of scripts, event handlers and outside links before it is shown.
(() => {
  const $ = (id) => document.getElementById(id);

  /** An element with attributes and children (strings become text nodes, never markup). */
  function el(tag, attrs = {}, ...children) {
    const node = document.createElement(tag);
    for (const [name, value] of Object.entries(attrs)) {
      if (value === undefined || value === null || value === false) continue;
      if (name === "class") node.className = value;
      // Through the CSSOM: the page's Content-Security-Policy refuses style attributes written as markup.
      else if (name === "style") node.style.cssText = value;
      else node.setAttribute(name, value === true ? "" : String(value));
    }
    for (const child of children.flat()) {
      if (child === undefined || child === null || child === false) continue;
      node.append(child instanceof Node ? child : document.createTextNode(String(child)));
    }
    return node;
  }

  /** A number as a person reads it: three significant digits, no exponent for everyday sizes. */
  function fmt(value, digits = 3) {
    if (typeof value !== "number" || !Number.isFinite(value)) return String(value);
    if (value === 0) return "0";
    const magnitude = Math.abs(value);
    if (magnitude >= 1e6 || magnitude < 0.001) return value.toPrecision(digits).replace(/\.?0+e/, "e");
    if (magnitude >= 10 ** digits || Number.isInteger(value)) return String(Math.round(value));
    const decimals = Math.max(0, digits - 1 - Math.floor(Math.log10(magnitude)));
    // Trailing zeros say nothing a reader needs: 1.40 reads as 1.4.
    return value.toFixed(decimals).replace(/(\.\d*?)0+$/, "$1").replace(/\.$/, "");
  }

  const words = (key) => key.replace(/_/g, " ");
  const LABELS = { healthy: "healthy", outer_race: "outer race fault", inner_race: "inner race fault", ball: "ball fault" };
  const LINES = {
    bpfo: ["BPFO", "outer race"],
    bpfi: ["BPFI", "inner race"],
    two_bsf: ["2×BSF", "ball"],
    ftf: ["FTF", "cage"],
    shaft_1x: ["1×", "shaft"],
    shaft_2x: ["2×", "shaft"],
  };
  const lineName = (line) => {
    const [name, part] = LINES[line] || [words(line), ""];
    return [name, part ? el("span", { class: "part" }, part) : null];
  };
  // Fields of an answer drawn in their own way; any other field goes to the generic list under its name.
  const KNOWN = new Set([
    "label", "scores", "sample_rate_hz", "shaft_speed_rpm", "duration_s", "window_s", "characteristic_frequencies",
    "windows", "warnings", "lines", "evidence", "model", "verdict", "severity", "plot", "speed", "baseline", "agreement",
  ]);

  const features = { units: false, isoGroup: false, plot: false };

  /** The API's JSON body, or its error message (the one error body of the service) as an Error. */
  async function api(path, options) {
    let response;
    try {
      response = await fetch(path, options);
    } catch (e) {
      throw new Error(`could not reach the service: ${e.message}`);
    }
    const text = await response.text();
    let body = null;
    try {
      body = text ? JSON.parse(text) : null;
    } catch (_) {
      body = null;
    }
    if (!response.ok) {
      const error = body && body.error;
      const message = error && error.message ? error.message : `${response.status} ${response.statusText}`;
      const field = error && error.field ? ` (field: ${error.field})` : "";
      throw new Error(`${message}${field}`);
    }
    return body;
  }

  function showFormError(message) {
    const box = $("form-error");
    box.textContent = message;
    box.hidden = !message;
  }

  async function loadModels() {
    const select = $("model");
    try {
      const list = await api("/v1/models");
      select.replaceChildren();
      if (!list.models.length) {
        select.append(el("option", { value: "" }, "no model is loaded"));
        showFormError("The service has no model loaded: upload one with PUT /v1/admin/models/{id}?default=true.");
        return;
      }
      for (const m of list.models) {
        const meta = m.metadata || {};
        const classes = (meta.classes || []).map(words).join(", ");
        const text = `${m.id}${m.default ? " · the default" : ""}${classes ? ` · ${classes}` : ""}`;
        const option = el("option", { value: m.id, selected: m.id === list.default }, text);
        option.dataset.describe = describeModel(meta);
        select.append(option);
      }
      const describe = () => {
        const chosen = select.selectedOptions[0];
        $("model-help").textContent = chosen && chosen.dataset.describe ? chosen.dataset.describe : "";
      };
      select.addEventListener("change", describe);
      describe();
    } catch (e) {
      select.replaceChildren(el("option", { value: "" }, "models could not be listed"));
      showFormError(`Models: ${e.message}`);
    }
  }

  /** What a model is for, in one line: its rig, and the speeds and rates it was trained on. */
  function describeModel(meta) {
    const t = meta.training || {};
    const range = (r, unit, digits) => (Array.isArray(r) ? (r[0] === r[1] ? `${fmt(r[0], digits)} ${unit}` : `${fmt(r[0], digits)}–${fmt(r[1], digits)} ${unit}`) : "");
    return [meta.rig, range(t.shaft_speed_rpm_range, "rpm", 4), range(t.sample_rate_hz_range, "Hz", 5)].filter(Boolean).join(" · ");
  }

  /** Which optional parameters the service takes, read from its own OpenAPI description. */
  async function detectFeatures() {
    try {
      const response = await fetch("/openapi.yaml");
      if (!response.ok) return;
      const yaml = await response.text();
      features.units = /name:\s*units\b/.test(yaml);
      features.isoGroup = /name:\s*iso_group\b/.test(yaml);
      features.plot = /enum:\s*\[[^\]]*\bplot\b/.test(yaml);
    } catch (_) {
      // Without the description the page sends only what every version takes.
    }
    $("severity-fields").hidden = !features.units;
    $("iso-group").closest(".field").hidden = !features.isoGroup;
  }

  function updateFileList() {
    const list = $("file-list");
    list.replaceChildren(...[...$("files").files].map((f) => el("li", {}, `${f.name} (${fmt(f.size / 1024)} KiB)`)));
  }

  function setUpDropZone() {
    const zone = $("drop-zone");
    const input = $("files");
    const stop = (e) => {
      e.preventDefault();
      e.stopPropagation();
    };
    for (const type of ["dragenter", "dragover"]) {
      zone.addEventListener(type, (e) => {
        stop(e);
        zone.classList.add("dragging");
      });
    }
    for (const type of ["dragleave", "drop"]) {
      zone.addEventListener(type, (e) => {
        stop(e);
        zone.classList.remove("dragging");
      });
    }
    zone.addEventListener("drop", (e) => {
      if (e.dataTransfer && e.dataTransfer.files.length) {
        input.files = e.dataTransfer.files;
        updateFileList();
      }
    });
    input.addEventListener("change", updateFileList);
  }

  /** A positive number from a field, `null` when empty; throws with the field's label when it is not one. */
  function positiveNumber(id, label) {
    const text = $(id).value.trim();
    if (!text) return null;
    const value = Number(text);
    if (!Number.isFinite(value) || value <= 0) throw new Error(`${label} must be a positive number, got '${text}'.`);
    return value;
  }

  async function submit(event) {
    event.preventDefault();
    showFormError("");
    const files = [...$("files").files];
    let rpm;
    let rate;
    try {
      if (!files.length) throw new Error("Choose or drop at least one recording file.");
      rpm = positiveNumber("rpm", "Shaft speed");
      rate = positiveNumber("rate", "Sample rate");
    } catch (e) {
      showFormError(e.message);
      return;
    }
    const form = new FormData();
    for (const f of files) form.append("file", f, f.name);
    if (rpm !== null) form.append("shaft_speed_rpm", String(rpm));
    if (rate !== null) form.append("sample_rate_hz", String(rate));
    const channel = $("channel").value.trim();
    if (channel) form.append("channel", channel);
    const model = $("model").value;
    if (model) form.append("model", model);
    const query = new URLSearchParams();
    if (features.plot) query.set("include", "plot");
    if (features.units && $("units").value) query.set("units", $("units").value);
    if (features.isoGroup && $("iso-group").value) query.set("iso_group", $("iso-group").value);
    const path = `/v1/diagnose/files${query.toString() ? `?${query}` : ""}`;

    const button = $("submit");
    button.disabled = true;
    $("status").textContent = `Diagnosing ${files.length} file${files.length > 1 ? "s" : ""}…`;
    try {
      const answer = await api(path, { method: "POST", body: form });
      const cards = answer.results.map(card);
      $("results").replaceChildren(...cards);
      const failed = answer.results.filter((r) => r.error).length;
      $("status").textContent = `Done: ${answer.results.length} file${answer.results.length > 1 ? "s" : ""}` +
        (failed ? `, ${failed} could not be diagnosed.` : ".");
      if (cards.length) cards[0].querySelector("h2").focus();
    } catch (e) {
      $("status").textContent = "";
      showFormError(e.message);
    } finally {
      button.disabled = false;
    }
  }

  /** One file's answer. */
  function card(entry, index) {
    const id = `result-${index}`;
    const heading = el("h2", { id, tabindex: "-1" }, entry.file || `file ${index + 1}`);
    const section = el("section", { class: "card", "aria-labelledby": id, "data-file": entry.file });
    if (entry.error) {
      section.append(
        el("div", { class: "card-head" }, heading),
        el("div", { class: "error", role: "alert" }, entry.error.message,
          entry.error.field ? el("span", {}, " ", el("code", {}, `field: ${entry.error.field}`)) : null),
      );
      return section;
    }
    const d = entry.diagnosis || {};
    const score = d.scores && typeof d.scores[d.label] === "number" ? d.scores[d.label] : null;
    const badge = el("span", { class: `verdict ${d.label === "healthy" ? "healthy" : "fault"}`, "data-label": d.label },
      LABELS[d.label] || words(String(d.label)));
    section.append(el("div", { class: "card-head" }, heading, badge, score !== null ? el("span", {}, `score ${score.toFixed(3)}`) : null));
    section.append(facts(d));
    if (d.verdict !== undefined) section.append(el("h3", {}, "Verdict"), verdict(d.verdict));
    if (d.severity) section.append(el("h3", {}, "Severity"), severity(d.severity));
    if (d.scores) section.append(el("h3", {}, "Scores"), scores(d.scores, d.label));
    if (Array.isArray(d.windows) && d.windows.length) section.append(el("h3", {}, "Windows"), windows(d.windows));
    if (Array.isArray(d.warnings) && d.warnings.length) section.append(el("h3", {}, "Warnings"), warnings(d.warnings));
    for (const key of ["speed", "baseline", "agreement"]) {
      if (d[key] !== undefined) section.append(el("h3", {}, words(key)), kv(d[key]));
    }
    for (const [key, value] of Object.entries(d)) {
      if (!KNOWN.has(key)) section.append(el("h3", {}, words(key)), kv(value));
    }
    if (Array.isArray(d.lines) && d.lines.length) section.append(el("h3", {}, "Fault lines in the envelope spectrum"), lines(d.lines));
    section.append(el("h3", {}, "Envelope spectrum"), spectrum(d.plot));
    section.append(el("details", {}, el("summary", {}, "The whole answer (JSON)"), el("pre", {}, JSON.stringify(entry, null, 2))));
    return section;
  }

  /** Where the speed came from, and what the record's spectrum says when the speed was stated. */
  function speedSource(s) {
    if (!s || !s.source) return "";
    const from = { estimated: "estimated from the record", file: "from the file", given: "given" }[s.source] || s.source;
    const says = s.source !== "estimated" && typeof s.estimate_rpm === "number" ? `; the record says ${fmt(s.estimate_rpm, 4)} rpm` : "";
    return ` (${from}${says})`;
  }

  function facts(d) {
    const items = [];
    if (d.model && d.model.id) items.push(`model ${d.model.id}`);
    if (typeof d.shaft_speed_rpm === "number") items.push(`${fmt(d.shaft_speed_rpm, 4)} rpm${speedSource(d.speed)}`);
    if (typeof d.sample_rate_hz === "number") items.push(`${fmt(d.sample_rate_hz, 5)} Hz`);
    if (typeof d.duration_s === "number") items.push(`${fmt(d.duration_s)} s`);
    if (Array.isArray(d.windows)) items.push(`${d.windows.length} window${d.windows.length === 1 ? "" : "s"} of ${fmt(d.window_s)} s`);
    return el("p", { class: "facts" }, items.map((t) => el("span", {}, t)));
  }

  function verdict(v) {
    if (v === null || typeof v !== "object") return el("p", { class: "big" }, String(v));
    const headline = v.label || v.summary || v.message || v.class;
    const rest = Object.fromEntries(Object.entries(v).filter(([k]) => !["label", "summary", "message", "class"].includes(k) || v[k] !== headline));
    return el("div", {}, headline ? el("p", {}, el("strong", {}, words(String(headline)))) : null, kv(rest));
  }

  function severity(s) {
    const zone = typeof s.zone === "string" ? s.zone : null;
    const limits = Array.isArray(s.zone_limits_mm_s) ? s.zone_limits_mm_s : null;
    const band = Array.isArray(s.band_hz) ? `${fmt(s.band_hz[0])}–${fmt(s.band_hz[1])} Hz` : "";
    const unit = s.unit === "m_s2" ? "m/s²" : s.unit || "";
    const parts = [];
    if (typeof s.velocity_rms_mm_s === "number") {
      parts.push(el("span", {}, el("span", { class: "big" }, `${fmt(s.velocity_rms_mm_s)} mm/s`), ` r.m.s. velocity ${band}`));
    }
    if (zone) parts.push(el("span", { class: `zone zone-${zone}`, title: "ISO 20816-3 evaluation zone" }, `zone ${zone}`));
    if (limits) parts.push(el("span", {}, `limits A/B ${fmt(limits[0])}, B/C ${fmt(limits[1])}, C/D ${fmt(limits[2])} mm/s`));
    if (typeof s.acceleration_rms === "number") parts.push(el("span", {}, `acceleration ${fmt(s.acceleration_rms)} ${unit} r.m.s., peak ${fmt(s.acceleration_peak)} ${unit}`));
    const rest = Object.fromEntries(Object.entries(s).filter(([k]) => ![
      "velocity_rms_mm_s", "band_hz", "zone", "zone_limits_mm_s", "acceleration_rms", "acceleration_peak", "unit", "note",
    ].includes(k)));
    return el("div", {}, el("p", { class: "severity" }, parts), Object.keys(rest).length ? kv(rest) : null,
      s.note ? el("p", { class: "help" }, s.note) : null);
  }

  function scores(scores, label) {
    const rows = Object.entries(scores).sort((a, b) => b[1] - a[1]);
    return el("div", { class: "scores", role: "list" }, rows.flatMap(([name, value]) => {
      const best = name === label;
      const width = Math.max(0, Math.min(100, 100 * value));
      return [
        el("span", { class: best ? "best" : "", role: "listitem" }, words(name)),
        el("span", { class: "bar", "aria-hidden": "true" }, el("span", { style: `width:${width.toFixed(1)}%` })),
        el("span", { class: `num${best ? " best" : ""}` }, value.toFixed(3)),
      ];
    }));
  }

  function windows(list) {
    const counts = {};
    for (const w of list) counts[w.label] = (counts[w.label] || 0) + 1;
    const summary = Object.entries(counts).map(([l, n]) => `${n} ${words(l)}`).join(", ");
    return el("div", {},
      el("p", { class: "help" }, summary),
      el("div", { class: "windows", role: "img", "aria-label": `window labels: ${summary}` },
        list.map((w) => el("span", { class: w.label === "healthy" ? "healthy" : "", title: `window ${w.index} at ${fmt(w.start_s)} s: ${words(w.label)}` }))));
  }

  function warnings(list) {
    return el("ul", { class: "warnings" }, list.map((w) => el("li", {}, el("code", {}, w.code), " ", w.message)));
  }

  function ratioCell(value) {
    if (typeof value !== "number") return el("td", {}, "–");
    return el("td", { class: `num${value >= 10 ? " strong" : value >= 3 ? " clear" : ""}` }, fmt(value));
  }

  function lines(list) {
    const harmonics = Math.max(...list.map((l) => (l.peak_to_background || []).length), 1);
    const head = el("tr", {}, el("th", { scope: "col" }, "line"), el("th", { scope: "col" }, "order"), el("th", { scope: "col" }, "Hz"),
      [...Array(harmonics).keys()].map((h) => el("th", { scope: "col" }, `harmonic ${h + 1}`)),
      el("th", { scope: "col" }, "±1× sidebands"));
    const rows = list.map((l) => el("tr", { "data-line": l.line },
      el("th", { scope: "row" }, ...lineName(l.line)),
      el("td", { class: "num" }, fmt(l.order)),
      el("td", { class: "num" }, fmt(l.hz, 4)),
      [...Array(harmonics).keys()].map((h) => ratioCell((l.peak_to_background || [])[h])),
      el("td", { class: "num" }, Array.isArray(l.shaft_sidebands_peak_to_background)
        ? l.shaft_sidebands_peak_to_background.map((v) => fmt(v)).join(" / ") : "")));
    return el("div", {},
      el("div", { class: "table-wrap" }, el("table", {}, el("thead", {}, head), el("tbody", {}, rows))),
      el("p", { class: "help" }, "Each figure is how many times the line stands above its local background (peak over the " +
        "median of the neighbouring orders): about 1–3 is the noise floor, 3 or more is marked, 10 or more stands out clearly."));
  }

  /** The service's SVG, cleaned of anything active, or a note saying where it will appear. */
  function spectrum(plot) {
    const text = typeof plot === "string" ? plot : plot && typeof plot.svg === "string" ? plot.svg : null;
    const node = text ? cleanSvg(text) : null;
    if (node) return el("figure", { class: "spectrum" }, node);
    return el("figure", { class: "spectrum" }, el("p", { class: "placeholder" },
      text ? "The service sent a spectrum picture that is not a valid SVG document."
        : "This service does not draw the spectrum picture yet; the line table above holds its figures."));
  }

  function cleanSvg(text) {
    const doc = new DOMParser().parseFromString(text, "image/svg+xml");
    const root = doc.documentElement;
    if (!root || root.localName !== "svg" || doc.getElementsByTagName("parsererror").length) return null;
    for (const n of root.querySelectorAll("script, foreignObject, iframe, object, embed")) n.remove();
    for (const n of [root, ...root.querySelectorAll("*")]) {
      for (const a of [...n.attributes]) {
        if (/^on/i.test(a.name) || (/href$/i.test(a.name) && !a.value.trim().startsWith("#"))) n.removeAttribute(a.name);
      }
    }
    root.setAttribute("role", "img");
    return document.importNode(root, true);
  }

  /** Any JSON value as a definition list a person can read. */
  function kv(value, depth = 0) {
    if (value === null || typeof value !== "object") return el("span", {}, typeof value === "number" ? fmt(value) : String(value));
    if (Array.isArray(value)) {
      if (value.every((v) => v === null || typeof v !== "object")) return el("span", {}, value.map((v) => (typeof v === "number" ? fmt(v) : String(v))).join(", "));
      if (depth >= 3) return el("code", {}, JSON.stringify(value));
      return el("div", {}, value.map((v) => kv(v, depth + 1)));
    }
    if (depth >= 3) return el("code", {}, JSON.stringify(value));
    return el("dl", { class: "kv" }, Object.entries(value).flatMap(([k, v]) => [el("dt", {}, words(k)), el("dd", {}, kv(v, depth + 1))]));
  }

  setUpDropZone();
  $("diagnose-form").addEventListener("submit", submit);
  loadModels();
  detectFeatures();
})();
