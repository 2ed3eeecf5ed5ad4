// The 3D replay of `orient report`: the sensor drawn as a board with its body axes, rotated by the
// estimated orientation (and, beside it, by the reference) at the time chosen with the slider or by
// playing. Plain canvas 2D (no WebGL, no library, no network): 6 faces and 3 arrows per view, sorted by
// depth and drawn back to front.
//
// Data (the JSON in <script id="replay-data">): {"frame": "enu"|"ned", "t": [s...], "q": [w,x,y,z,...]
// (q_earth_body per frame, flattened), optional "ref" (same layout, null where there is none), optional
// "err" (total error, deg)}.
//
// "#t=SECONDS" in the URL opens the replay at that time. Opened with "#selftest" in the URL, the page
// draws the start frame, moves the slider to the middle (through the same input event as a user) and
// writes on <body>: data-replay-frames, data-replay-ink
// (non-white pixels of the start frame), data-replay-diff (pixels that differ between the two frames),
// data-replay-ref-ink (the reference view's non-white pixels, -1 without one); a headless browser's DOM
// dump then tells whether the views render and move.
(function () {
  'use strict';
  var el = document.getElementById('replay-data');
  if (!el) return;
  var D = JSON.parse(el.textContent);
  var N = D.t.length;
  var views = [{ canvas: document.getElementById('replay-est'), q: D.q }];
  if (D.ref) views.push({ canvas: document.getElementById('replay-ref'), q: D.ref });
  var slider = document.getElementById('replay-slider');
  var play = document.getElementById('replay-play');
  var speed = document.getElementById('replay-speed');
  var readout = document.getElementById('replay-readout');
  var cam = { az: -60 * Math.PI / 180, el: 25 * Math.PI / 180 };
  var cur = 0;

  // Earth frame -> display frame (east, north, up).
  var ned = D.frame === 'ned';
  function toDisplay(p) { return ned ? [p[1], p[0], -p[2]] : p; }

  // Rotate body vector v by the unit quaternion q = (w, x, y, z): v' = q v q*.
  function rotate(q, v) {
    var w = q[0], x = q[1], y = q[2], z = q[3];
    var tx = 2 * (y * v[2] - z * v[1]), ty = 2 * (z * v[0] - x * v[2]), tz = 2 * (x * v[1] - y * v[0]);
    return [v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx)];
  }

  function quatAt(arr, i) {
    var w = arr[4 * i], x = arr[4 * i + 1], y = arr[4 * i + 2], z = arr[4 * i + 3];
    if (w === null || x === null || y === null || z === null) return null;
    var n = Math.sqrt(w * w + x * x + y * y + z * z);
    return n > 1e-9 ? [w / n, x / n, y / n, z / n] : null;
  }

  // ZYX roll, pitch, yaw in degrees, for the readout.
  function euler(q) {
    var w = q[0], x = q[1], y = q[2], z = q[3], d = 180 / Math.PI;
    var sp = Math.max(-1, Math.min(1, 2 * (w * y - x * z)));
    return [Math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)) * d, Math.asin(sp) * d,
      Math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)) * d];
  }

  // Camera: orthonormal right / up / towards-viewer vectors from azimuth and elevation.
  function basis() {
    var ca = Math.cos(cam.az), sa = Math.sin(cam.az), ce = Math.cos(cam.el), se = Math.sin(cam.el);
    return { r: [-sa, ca, 0], u: [-se * ca, -se * sa, ce], c: [ce * ca, ce * sa, se] };
  }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

  // The board: half sizes along body x, y, z; faces as vertex indices (outward normal by the right hand).
  var H = [1.0, 0.62, 0.14];
  var V = [];
  for (var i = 0; i < 8; i++) V.push([(i & 1 ? 1 : -1) * H[0], (i & 2 ? 1 : -1) * H[1], (i & 4 ? 1 : -1) * H[2]]);
  var FACES = [
    { v: [1, 3, 7, 5], n: [1, 0, 0], col: [214, 96, 77] }, { v: [0, 4, 6, 2], n: [-1, 0, 0], col: [150, 150, 150] },
    { v: [2, 6, 7, 3], n: [0, 1, 0], col: [102, 170, 102] }, { v: [0, 1, 5, 4], n: [0, -1, 0], col: [150, 150, 150] },
    { v: [4, 5, 7, 6], n: [0, 0, 1], col: [96, 140, 214] }, { v: [0, 2, 3, 1], n: [0, 0, -1], col: [120, 120, 120] }
  ];
  var AXES = [{ d: [1.7, 0, 0], col: '#d62728', name: 'x' }, { d: [0, 1.35, 0], col: '#2ca02c', name: 'y' },
    { d: [0, 0, 1.0], col: '#1f77b4', name: 'z' }];
  var LIGHT = [0.35, -0.45, 0.82];

  function draw(view, q, missing) {
    var cv = view.canvas, ctx = cv.getContext('2d');
    var W = cv.width, Hh = cv.height, B = basis(), s = Math.min(W, Hh) * 0.22, dist = 7;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, W, Hh);
    function proj(p) {
      var f = dist / (dist - dot(p, B.c));
      return [W / 2 + s * f * dot(p, B.r), Hh * 0.55 - s * f * dot(p, B.u), dot(p, B.c)];
    }
    // Ground grid at z = -1.3 with the compass directions.
    ctx.lineWidth = 1;
    ctx.strokeStyle = '#e3e3e3';
    var g = -1.3, k, a, b;
    for (k = -3; k <= 3; k++) {
      a = proj([k, -3, g]); b = proj([k, 3, g]);
      ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
      a = proj([-3, k, g]); b = proj([3, k, g]);
      ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
    }
    ctx.fillStyle = '#999';
    ctx.font = '12px sans-serif';
    [['N', [0, 3.4, g]], ['E', [3.4, 0, g]], ['S', [0, -3.4, g]], ['W', [-3.4, 0, g]]].forEach(function (m) {
      var p = proj(m[1]);
      ctx.fillText(m[0], p[0] - 4, p[1] + 4);
    });
    if (!q) {
      ctx.fillStyle = '#888';
      ctx.fillText(missing, 10, 20);
      return;
    }
    var P = V.map(function (v) { return toDisplay(rotate(q, v)); });
    var items = [];
    FACES.forEach(function (f) {
      var n = toDisplay(rotate(q, f.n));
      var depth = 0;
      f.v.forEach(function (i) { depth += dot(P[i], B.c) / 4; });
      if (dot(n, B.c) <= 0) return;  // facing away: hidden by the board itself
      var shade = 0.55 + 0.45 * Math.max(0, dot(n, LIGHT));
      items.push({ depth: depth, face: f, shade: shade });
    });
    AXES.forEach(function (ax) {
      var tip = toDisplay(rotate(q, ax.d));
      items.push({ depth: dot(tip, B.c) * 0.75, axis: ax, tip: tip });
    });
    items.sort(function (p, r) { return p.depth - r.depth; });
    var o = proj([0, 0, 0]);
    items.forEach(function (it) {
      if (it.face) {
        var c = it.face.col;
        ctx.fillStyle = 'rgb(' + Math.round(c[0] * it.shade) + ',' + Math.round(c[1] * it.shade) + ',' +
          Math.round(c[2] * it.shade) + ')';
        ctx.strokeStyle = '#333';
        ctx.beginPath();
        it.face.v.forEach(function (i, j) {
          var p = proj(P[i]);
          if (j === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
        });
        ctx.closePath();
        ctx.fill();
        ctx.stroke();
      } else {
        var t = proj(it.tip);
        ctx.strokeStyle = it.axis.col;
        ctx.fillStyle = it.axis.col;
        ctx.lineWidth = 3;
        ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(t[0], t[1]); ctx.stroke();
        ctx.beginPath(); ctx.arc(t[0], t[1], 4, 0, 2 * Math.PI); ctx.fill();
        ctx.font = 'bold 13px sans-serif';
        ctx.fillText(it.axis.name, t[0] + 6, t[1] - 4);
        ctx.lineWidth = 1;
      }
    });
  }

  function fmt(v, w) { var s = v.toFixed(1); while (s.length < w) s = ' ' + s; return s; }

  function show(i) {
    cur = Math.max(0, Math.min(N - 1, i | 0));
    var lines = 't = ' + D.t[cur].toFixed(2) + ' s';
    if (D.err && D.err[cur] !== null) lines += ', error ' + D.err[cur].toFixed(2) + '°';
    views.forEach(function (v, k) {
      var q = quatAt(v.q, cur);
      draw(v, q, k ? 'no reference at this time' : 'no estimate at this time');
      lines += (k ? '\nreference ' : '\nestimate  ');
      if (q) {
        var e = euler(q);
        lines += 'roll ' + fmt(e[0], 6) + '°  pitch ' + fmt(e[1], 5) + '°  yaw ' + fmt(e[2], 6) + '°';
      } else {
        lines += '–';
      }
    });
    readout.textContent = lines;
    if (String(slider.value) !== String(cur)) slider.value = String(cur);
  }

  // Playback: advance by real time × speed, frame found by its time stamp.
  var playing = false, t0 = 0, wall0 = 0;
  function frameAt(t) {
    var lo = 0, hi = N - 1;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (D.t[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function tick(now) {
    if (!playing) return;
    var t = t0 + (now - wall0) / 1000 * parseFloat(speed.value);
    var i = frameAt(t);
    show(i);
    if (i >= N - 1) { setPlaying(false); return; }
    window.requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    playing = on;
    play.textContent = on ? '❚❚ pause' : '▶ play';
    if (on) {
      if (cur >= N - 1) show(0);
      t0 = D.t[cur];
      wall0 = performance.now();
      window.requestAnimationFrame(tick);
    }
  }
  play.addEventListener('click', function () { setPlaying(!playing); });
  speed.addEventListener('change', function () { if (playing) { t0 = D.t[cur]; wall0 = performance.now(); } });
  slider.addEventListener('input', function () {
    show(parseInt(slider.value, 10));
    if (playing) { t0 = D.t[cur]; wall0 = performance.now(); }
  });

  // Dragging a view turns the camera of both.
  views.forEach(function (v) {
    var drag = null;
    v.canvas.addEventListener('pointerdown', function (e) { drag = [e.clientX, e.clientY]; v.canvas.setPointerCapture(e.pointerId); });
    v.canvas.addEventListener('pointerup', function () { drag = null; });
    v.canvas.addEventListener('pointermove', function (e) {
      if (!drag) return;
      cam.az -= (e.clientX - drag[0]) * 0.01;
      cam.el = Math.max(-1.4, Math.min(1.4, cam.el + (e.clientY - drag[1]) * 0.01));
      drag = [e.clientX, e.clientY];
      show(cur);
    });
  });

  // Start at the first frame that has every view's orientation (a reference may begin late).
  var start = 0;
  while (start < N - 1 && views.some(function (v) { return !quatAt(v.q, start); })) start++;
  if (start === N - 1 && views.some(function (v) { return !quatAt(v.q, start); })) start = 0;
  // "#t=SECONDS" in the URL opens the replay at that time (e.g. to link to a moment).
  var mt = /(?:^#|[#&])t=([0-9.]+)/.exec(window.location.hash);
  if (mt) start = frameAt(D.t[0] + parseFloat(mt[1]));
  slider.max = String(N - 1);
  show(start);

  if (window.location.hash.indexOf('selftest') >= 0) {
    var c0 = views[0].canvas, ctx0 = c0.getContext('2d');
    var img0 = ctx0.getImageData(0, 0, c0.width, c0.height).data;
    var ink = 0, i2;
    for (i2 = 0; i2 < img0.length; i2 += 4) if (img0[i2] < 250 || img0[i2 + 1] < 250 || img0[i2 + 2] < 250) ink++;
    var refInk = -1;
    if (views.length > 1) {
      var c1 = views[1].canvas, d1 = c1.getContext('2d').getImageData(0, 0, c1.width, c1.height).data;
      refInk = 0;
      for (i2 = 0; i2 < d1.length; i2 += 4) if (d1[i2] < 250 || d1[i2 + 1] < 250 || d1[i2 + 2] < 250) refInk++;
    }
    slider.value = String(Math.floor((N - 1) / 2));
    slider.dispatchEvent(new Event('input'));
    var img1 = ctx0.getImageData(0, 0, c0.width, c0.height).data, diff = 0;
    for (i2 = 0; i2 < img0.length; i2 += 4) {
      if (img0[i2] !== img1[i2] || img0[i2 + 1] !== img1[i2 + 1] || img0[i2 + 2] !== img1[i2 + 2]) diff++;
    }
    document.body.setAttribute('data-replay-frames', String(N));
    document.body.setAttribute('data-replay-ink', String(ink));
    document.body.setAttribute('data-replay-diff', String(diff));
    document.body.setAttribute('data-replay-ref-ink', String(refInk));
    document.body.setAttribute('data-replay-slider', String(slider.value));
  }
})();
