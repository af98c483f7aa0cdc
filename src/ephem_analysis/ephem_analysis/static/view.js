// ephem view: draws the frames the local server hands out (ephem_analysis/view_model.py).
// Plain JS and canvas, no external assets. Live mode polls /api/frames for new frames and
// /api/status for the clock; replay mode loads every frame of the bag and plays it locally.
// For tests, the element #ephem-state carries data-* attributes and window.ephemState the
// same values (mode, step, robots drawn, frames, playing, ...).
"use strict";

(function () {
  const POLL_MS = 250;
  const state = {
    meta: null, frames: [], index: -1, playing: true, rate: 10,  // live: playing = following the run
    status: {}, next: 0, lastTick: 0, robotsDrawn: 0, targetsDrawn: 0, error: "",
  };
  window.ephemState = {};

  const $ = (id) => document.getElementById(id);
  const arena = $("arena"), chartK = $("chart-knowledge"), chartT = $("chart-targets");

  function popcount(m) { let n = 0; for (let c = 0; c < 4; c++) n += (m >> c) & 1; return n; }

  async function getJSON(url) {
    const response = await fetch(url, { cache: "no-store" });
    if (!response.ok) throw new Error(url + ": HTTP " + response.status);
    return response.json();
  }

  // ------------------------------------------------------------------ arena

  function arenaTransform() {
    const a = state.meta.arena, pad = 14;
    const s = Math.min((arena.width - 2 * pad) / a.width, (arena.height - 2 * pad) / a.height);
    const ox = (arena.width - s * a.width) / 2, oy = (arena.height + s * a.height) / 2;
    return { s, x: (x) => ox + s * x, y: (y) => oy - s * y };
  }

  function drawArena(frame) {
    const ctx = arena.getContext("2d"), meta = state.meta, a = meta.arena, pal = meta.palette;
    const t = arenaTransform();
    ctx.clearRect(0, 0, arena.width, arena.height);
    // zones
    for (let c = 0; c < 4; c++) {
      const z = a.zone_size;
      const x0 = (c === 1 || c === 2) ? a.width - z : 0, y0 = (c === 2 || c === 3) ? a.height - z : 0;
      ctx.globalAlpha = 0.22; ctx.fillStyle = pal.targets[c];
      ctx.fillRect(t.x(x0), t.y(y0 + z), t.s * z, t.s * z);
      ctx.globalAlpha = 1; ctx.strokeStyle = pal.targets[c]; ctx.lineWidth = 1.5;
      ctx.strokeRect(t.x(x0), t.y(y0 + z), t.s * z, t.s * z);
    }
    ctx.strokeStyle = "#222"; ctx.lineWidth = 2;
    ctx.strokeRect(t.x(0), t.y(a.height), t.s * a.width, t.s * a.height);
    state.robotsDrawn = 0; state.targetsDrawn = 0;
    if (!frame) return;
    // free targets
    const ts = Math.max(3, t.s * 0.09);
    for (const [x, y, c] of frame.targets) {
      ctx.fillStyle = pal.targets[c];
      ctx.fillRect(t.x(x) - ts, t.y(y) - ts, 2 * ts, 2 * ts);
      state.targetsDrawn++;
    }
    // robots
    const r = Math.max(6, t.s * meta.robot_radius);
    for (const [x, y, theta, known, learned, carried, queries, passive, buffered, buffer] of frame.robots) {
      const px = t.x(x), py = t.y(y), innate = known & ~learned;
      if (queries) {  // open query: a ring, one arc per colour asked for
        const asked = [0, 1, 2, 3].filter((c) => (queries >> c) & 1);
        asked.forEach((c, k) => {
          ctx.beginPath(); ctx.strokeStyle = pal.targets[c]; ctx.lineWidth = 2.5;
          const a0 = -Math.PI / 2 + (2 * Math.PI * k) / asked.length;
          ctx.arc(px, py, r + 5, a0, a0 + (2 * Math.PI) / asked.length - 0.15);
          ctx.stroke();
        });
      }
      ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI);
      ctx.fillStyle = pal.knowledge[popcount(known)]; ctx.fill();
      ctx.lineWidth = innate ? 2.5 : 1; ctx.strokeStyle = innate ? "#111" : "#777"; ctx.stroke();
      ctx.beginPath(); ctx.moveTo(px, py);  // heading
      ctx.lineTo(px + r * Math.cos(theta), py - r * Math.sin(theta));
      ctx.strokeStyle = "#333"; ctx.lineWidth = 1.2; ctx.stroke();
      if (buffer) {  // ebu: overheard subtrees waiting in the buffer: a dashed grey ring
        ctx.beginPath(); ctx.setLineDash([3, 3]); ctx.arc(px, py, r + 2.5, 0, 2 * Math.PI);
        ctx.strokeStyle = "#555"; ctx.lineWidth = 1.5; ctx.stroke(); ctx.setLineDash([]);
      }
      const direct = learned & ~(passive || 0) & ~(buffered || 0);
      if (passive) {  // learned by eavesdropping (eu): a white ring
        ctx.beginPath(); ctx.arc(px, py, Math.max(3.5, r * 0.62), 0, 2 * Math.PI);
        ctx.strokeStyle = "#fff"; ctx.lineWidth = 2.5; ctx.stroke();
      }
      if (buffered) {  // grafted from the buffer (ebu): a white square
        const q = Math.max(2.5, r * 0.32);
        ctx.fillStyle = "#fff"; ctx.strokeStyle = "#333"; ctx.lineWidth = 1;
        ctx.fillRect(px - q, py - q, 2 * q, 2 * q); ctx.strokeRect(px - q, py - q, 2 * q, 2 * q);
      }
      if (direct) {  // learned by asking: a white dot
        ctx.beginPath(); ctx.arc(px, py, Math.max(2.5, r * (buffered ? 0.2 : 0.35)), 0, 2 * Math.PI);
        ctx.fillStyle = "#fff"; ctx.fill(); ctx.lineWidth = 1; ctx.strokeStyle = "#333"; ctx.stroke();
      }
      if (carried !== 255) {  // carried target, in front of the robot
        const cx = px + (r + 3) * Math.cos(theta), cy = py - (r + 3) * Math.sin(theta);
        ctx.fillStyle = pal.targets[carried]; ctx.strokeStyle = "#111"; ctx.lineWidth = 1;
        ctx.fillRect(cx - ts, cy - ts, 2 * ts, 2 * ts); ctx.strokeRect(cx - ts, cy - ts, 2 * ts, 2 * ts);
      }
      state.robotsDrawn++;
    }
  }

  // ----------------------------------------------------------------- charts

  function niceCeil(v) {  // the next 1, 2, 5 x 10^k at or above v
    const p = Math.pow(10, Math.floor(Math.log10(Math.max(1, v))));
    for (const m of [1, 2, 5, 10]) if (m * p >= v) return m * p;
    return 10 * p;
  }

  function formatCount(v) {
    if (v >= 1e6) return +(v / 1e6).toFixed(2) + "M";
    if (v >= 1e4) return +(v / 1e3).toFixed(1) + "k";
    return String(Math.round(v));
  }

  function chartRange() {
    // Replay: the whole trial. Live: grows with the run (a long trial would squash the curves).
    const all = Math.max(1, state.meta.iterations);
    if (state.meta.mode !== "live") return all;
    const last = state.frames.length ? state.frames[state.frames.length - 1].step + 1 : 0;
    return Math.min(all, niceCeil(Math.max(1000, 1.2 * Math.max(last, state.status.clock_step || 0))));
  }

  function drawChart(canvas, label, key, ymax, colour, upto) {
    const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
    const L = 44, R = 22, T = 20, B = 28;
    const xmax = chartRange();
    const X = (v) => L + ((W - L - R) * v) / xmax, Y = (v) => H - B - ((H - T - B) * v) / ymax;
    ctx.clearRect(0, 0, W, H);
    ctx.fillStyle = "#222"; ctx.font = "12px sans-serif"; ctx.textAlign = "left";
    ctx.fillText(label, L, 13);
    ctx.strokeStyle = "#ccc"; ctx.lineWidth = 1; ctx.fillStyle = "#666"; ctx.textAlign = "right";
    for (let k = 0; k <= 4; k++) {
      const v = (ymax * k) / 4;
      ctx.beginPath(); ctx.moveTo(L, Y(v)); ctx.lineTo(W - R, Y(v)); ctx.stroke();
      ctx.fillText(String(Math.round(v)), L - 4, Y(v) + 4);
    }
    ctx.textAlign = "center";
    for (let k = 0; k <= 4; k++) {
      const v = (xmax * k) / 4;
      ctx.fillText(formatCount(v), X(v), H - B + 15);
    }
    ctx.fillText("iterations", (L + W - R) / 2, H - 2);
    if (upto < 0) return;
    ctx.beginPath(); ctx.strokeStyle = colour; ctx.lineWidth = 2;
    for (let i = 0; i <= upto; i++) {
      const f = state.frames[i], px = X(f.step + 1), py = Y(f[key]);
      if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
    }
    ctx.stroke();
    const f = state.frames[upto];
    ctx.beginPath(); ctx.fillStyle = colour; ctx.arc(X(f.step + 1), Y(f[key]), 3.5, 0, 2 * Math.PI); ctx.fill();
  }

  // ------------------------------------------------------------------ state

  function shownStep(frame) {
    const clock = state.status.clock_step;
    if (state.meta.mode === "live" && state.playing && typeof clock === "number" && clock >= 0) {
      return Math.max(clock, frame ? frame.step : -1);
    }
    return frame ? frame.step : -1;
  }

  function render() {
    const frame = state.index >= 0 ? state.frames[state.index] : null;
    drawArena(frame);
    drawChart(chartK, "Knowledge %", "knowledge_pct", 100, "#5e3c99", state.index);
    drawChart(chartT, "targets collected", "delivered", Math.max(1, state.meta.targets_total), "#1b7a1b", state.index);
    const step = shownStep(frame);
    $("step").textContent = step >= 0 ? String(step) : "–";
    $("of").textContent = " / " + state.meta.iterations;
    $("knowledge").textContent = frame ? frame.knowledge_pct.toFixed(1) + " %" : "–";
    $("delivered").textContent = frame ? frame.delivered + " / " + state.meta.targets_total : "–";
    const by = frame && frame.learned_by ? frame.learned_by : null;
    $("learned").textContent = by ? `${by[0]} asked · ${by[1]} overheard · ${by[2]} from buffer` : "–";
    let speed;
    if (state.meta.mode === "live") speed = state.status.speed;
    else speed = state.playing ? state.rate * state.meta.state_period : 0;
    $("speed").textContent = typeof speed === "number" ? Math.round(speed) + " it/s" : "–";
    const seek = $("seek");
    seek.max = String(Math.max(0, state.frames.length - 1));
    if (document.activeElement !== seek) seek.value = String(Math.max(0, state.index));
    $("play").textContent = state.playing ? "pause" : (state.meta.mode === "live" ? "live" : "play");
    const st = $("status");
    if (state.error) { st.textContent = state.error; st.className = "status stopped"; }
    else if (state.meta.mode === "live") {
      const s = state.status.state || "waiting";
      const waiting = "live · waiting for the trial" + (state.meta.start_hint ? ": " + state.meta.start_hint : "");
      const text = { waiting: waiting, running: "live · running", stopped: "live · the world stopped" };
      st.textContent = text[s] || s; st.className = "status " + s;
    } else {
      st.textContent = "replay of " + (state.meta.bag || "a bag") + " · " + state.frames.length + " frames";
      st.className = "status";
    }
    publishState(step, frame);
  }

  function publishState(step, frame) {
    const values = {
      mode: state.meta.mode, step: step, frameStep: frame ? frame.step : -1, robots: state.robotsDrawn,
      targets: state.targetsDrawn, frames: state.frames.length, frameIndex: state.index, playing: state.playing,
      knowledge: frame ? frame.knowledge_pct : null, delivered: frame ? frame.delivered : null,
      speed: $("speed").textContent, error: state.error,
    };
    window.ephemState = values;
    const el = $("ephem-state");
    el.dataset.mode = values.mode; el.dataset.step = String(step); el.dataset.frameStep = String(values.frameStep);
    el.dataset.robots = String(values.robots); el.dataset.targets = String(values.targets);
    el.dataset.frames = String(values.frames); el.dataset.frameIndex = String(values.frameIndex);
    el.dataset.playing = String(values.playing);
    el.dataset.knowledge = values.knowledge === null ? "" : String(values.knowledge);
    el.dataset.delivered = values.delivered === null ? "" : String(values.delivered);
  }

  // --------------------------------------------------------------- controls

  function seekTo(i) {
    if (!state.frames.length) return;
    state.index = Math.max(0, Math.min(state.frames.length - 1, i));
    if (state.meta.mode === "live") state.playing = state.index === state.frames.length - 1;
    render();
  }

  function setPlaying(on) {
    state.playing = on;
    if (state.meta.mode === "live" && on && state.frames.length) state.index = state.frames.length - 1;
    if (state.meta.mode === "replay" && on && state.index >= state.frames.length - 1) state.index = 0;
    state.lastTick = performance.now();
    render();
  }

  window.ephemControl = { play: () => setPlaying(true), pause: () => setPlaying(false), seek: seekTo };

  function bindControls() {
    $("play").addEventListener("click", () => setPlaying(!state.playing));
    $("seek").addEventListener("input", (e) => { state.playing = false; seekTo(Number(e.target.value)); });
    $("rate").addEventListener("change", (e) => { state.rate = Number(e.target.value); render(); });
    document.addEventListener("keydown", (e) => {
      if (e.key === " ") { e.preventDefault(); setPlaying(!state.playing); }
      else if (e.key === "ArrowRight") seekTo(state.index + 1);
      else if (e.key === "ArrowLeft") seekTo(state.index - 1);
    });
    const live = state.meta.mode === "live";
    $("rate-label").hidden = live;
  }

  function legend() {
    // The text is the movie's too (ephem_analysis/legend.py, sent in the metadata).
    const pal = state.meta.palette, lg = state.meta.legend;
    let html = `<div><b>${lg.robots}</b>:`;
    for (let k = 0; k <= 4; k++) html += `<span class="sw" style="background:${pal.knowledge[k]}"></span>${k}`;
    html += `</div><div>${lg.marks.join(" · ")}</div>`;
    html += `<div><b>${lg.targets}</b>:`;
    for (let c = 0; c < 4; c++) html += `<span class="sw sq" style="background:${pal.targets[c]}"></span>${lg.target_names[c]}`;
    html += "</div>";
    const m = state.meta;
    html += `<div>${m.robots.length} robots (${m.kinds}), memory ${m.memory_duration} it × ${m.memory_size}, learning ${m.learning_mode || (m.sharing ? "qru" : "none")}, seed ${m.seed}</div>`;
    $("legend").innerHTML = html;
  }

  // ------------------------------------------------------------------ loops

  async function pollLive() {
    try {
      const data = await getJSON("api/frames?from=" + state.next);
      state.error = "";
      if (data.frames.length) {
        state.frames.push(...data.frames);
        state.next = data.next;
        if (state.playing) state.index = state.frames.length - 1;
      }
      state.status = data.status || {};
    } catch (err) {
      state.error = "the viewer's server is gone (" + err.message + ")";
    }
    render();
    setTimeout(pollLive, POLL_MS);
  }

  async function loadReplay() {
    while (true) {
      const data = await getJSON("api/frames?from=" + state.next);
      state.frames.push(...data.frames);
      state.next = data.next;
      state.status = data.status || {};
      if (!data.frames.length || state.next >= (data.status.frames || 0)) break;
    }
    state.index = state.frames.length ? 0 : -1;
    state.lastTick = performance.now();
    render();
    requestAnimationFrame(tickReplay);
  }

  function tickReplay(now) {
    if (state.playing && state.frames.length) {
      const every = 1000 / state.rate;
      if (now - state.lastTick >= every) {
        const steps = Math.floor((now - state.lastTick) / every);
        state.lastTick += steps * every;
        if (state.index >= state.frames.length - 1) state.playing = false;
        else state.index = Math.min(state.frames.length - 1, state.index + steps);
        render();
      }
    } else {
      state.lastTick = now;
    }
    requestAnimationFrame(tickReplay);
  }

  async function start() {
    try {
      state.meta = await getJSON("api/meta");
    } catch (err) {
      $("status").textContent = "cannot reach the viewer's server: " + err.message;
      return;
    }
    $("title").textContent = state.meta.name + " · " + state.meta.mode;
    document.title = "ephem " + state.meta.mode + " · " + state.meta.name;
    legend();
    bindControls();
    render();
    if (state.meta.mode === "live") pollLive(); else loadReplay().catch((err) => { state.error = err.message; render(); });
  }

  start();
})();
