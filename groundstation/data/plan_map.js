// plan.html's map: draws the plan's data (groundstation/plan_html.py) with Leaflet.
// Every text from the plan (names, ids, reasons) reaches the page as a DOM text node
// (textContent), never as HTML, except the layer control's labels, which Leaflet sets as
// HTML: those are escaped first.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("plan-data").textContent);
  var features = data.geojson.features;
  var ZONE = "#c0392b", ZONE_EDGE = "#7b241c", UNASSIGNED = "#7f8c8d", MISS = "#d62728";

  function el(tag, text, className) {
    var node = document.createElement(tag);
    if (text !== undefined && text !== null) node.textContent = String(text);
    if (className) node.className = className;
    return node;
  }

  function escapeHtml(text) {
    return String(text).replace(/[&<>"']/g, function (c) {
      return "&#" + c.charCodeAt(0) + ";";
    });
  }

  function plural(n, word) { return n + " " + word + (n === 1 ? "" : "s"); }

  function ll(c) { return [c[1], c[0]]; }  // GeoJSON [lon, lat] -> Leaflet [lat, lon]

  function ofKind(kind, vehicle) {
    return features.filter(function (f) {
      var p = f.properties;
      return p.kind === kind && (vehicle === undefined || p.vehicle === vehicle);
    });
  }

  function seconds(s) {
    if (s === null || s === undefined) return "-";
    var m = Math.floor(s / 60);
    return s.toFixed(1) + " s" + (m > 0 ? " (" + m + " min " + Math.round(s - 60 * m) + " s)" : "");
  }

  function popupTable(title, rows) {
    var box = el("div", null, "mp-popup");
    box.appendChild(el("h3", title));
    var table = el("table");
    rows.forEach(function (row) {
      var tr = el("tr");
      tr.appendChild(el("td", row[0]));
      tr.appendChild(el("td", row[1], row[2] ? "bad" : ""));
      table.appendChild(tr);
    });
    box.appendChild(table);
    return box;
  }

  var map = L.map("map", { zoomSnap: 0.25, preferCanvas: false });
  if (data.tiles) {
    L.tileLayer(data.tiles, { maxZoom: 19, className: "mp-tiles" }).addTo(map);
  }
  L.control.scale({ imperial: false, maxWidth: 180, position: "bottomleft" }).addTo(map);
  document.getElementById("title").textContent = data.name;
  document.getElementById("summary").textContent = data.summary;

  var overlays = [];  // [label (plain text), layer]
  var bounds = L.latLngBounds([]);

  function zonesLayers() {
    var zones = L.layerGroup(), margins = L.layerGroup();
    ofKind("no_fly_zone").forEach(function (f) {
      var poly = L.polygon(f.geometry.coordinates.map(function (r) { return r.map(ll); }), {
        color: ZONE_EDGE, weight: 1, fillColor: ZONE, fillOpacity: 0.45, className: "mp-zone"
      }).bindPopup(popupTable("no-fly zone " + f.properties.id, []));
      poly.bindTooltip(el("span", f.properties.id), {
        permanent: true, direction: "center", className: "mp-label"
      });
      zones.addLayer(poly);
      bounds.extend(poly.getBounds());
    });
    ofKind("safety_margin").forEach(function (f) {
      var poly = L.polygon(f.geometry.coordinates.map(function (r) { return r.map(ll); }), {
        color: ZONE_EDGE, weight: 1, dashArray: "6 4", fill: false, interactive: false,
        className: "mp-margin"
      });
      margins.addLayer(poly);
      bounds.extend(poly.getBounds());
    });
    var km = data.safety_distance_m / 1000;
    overlays.push(["no-fly zones", zones]);
    overlays.push(["safety margins (" + km + " km)", margins]);
  }

  function arrowIcon(colour, heading, cls) {
    var ns = "http://www.w3.org/2000/svg";
    var svg = document.createElementNS(ns, "svg");
    svg.setAttribute("width", "44");
    svg.setAttribute("height", "44");
    svg.setAttribute("viewBox", "-22 -22 44 44");
    var g = document.createElementNS(ns, "g");
    if (heading !== null) {
      g.setAttribute("transform", "rotate(" + Number(heading) + ")");
      var arrow = document.createElementNS(ns, "path");
      arrow.setAttribute("d", "M0,-21 L6,-9 L1.5,-10 L1.5,0 L-1.5,0 L-1.5,-10 L-6,-9 Z");
      arrow.setAttribute("fill", colour);
      arrow.setAttribute("stroke", "#000");
      arrow.setAttribute("stroke-width", "0.6");
      g.appendChild(arrow);
    }
    var dot = document.createElementNS(ns, "circle");
    dot.setAttribute("r", "6");
    dot.setAttribute("fill", colour);
    dot.setAttribute("stroke", "#000");
    dot.setAttribute("stroke-width", "1");
    g.appendChild(dot);
    svg.appendChild(g);
    return L.divIcon({ html: svg, className: "mp-start" + cls, iconSize: [44, 44],
      iconAnchor: [22, 22] });
  }

  // Arrowheads along a track, pointing the way it is flown: at every sixth of its length.
  // Web Mercator is conformal, so the compass bearing is also the rotation on screen.
  function directionArrows(latlngs, colour, cls) {
    var arrows = [], along = [0], k;
    for (k = 1; k < latlngs.length; k++) {
      along.push(along[k - 1] + L.latLng(latlngs[k - 1]).distanceTo(latlngs[k]));
    }
    var total = along[along.length - 1], n = 6;
    for (var j = 1; j < n && total > 0; j++) {
      var at = total * j / n;
      for (k = 1; k < along.length - 1 && along[k] < at; k++) { /* find the segment */ }
      var a = L.latLng(latlngs[k - 1]), b = L.latLng(latlngs[k]);
      var f = (at - along[k - 1]) / Math.max(along[k] - along[k - 1], 1e-9);
      var mid = L.latLng(a.lat + f * (b.lat - a.lat), a.lng + f * (b.lng - a.lng));
      var east = (b.lng - a.lng) * Math.cos(a.lat * Math.PI / 180), north = b.lat - a.lat;
      var bearing = Math.atan2(east, north) * 180 / Math.PI;
      arrows.push(L.marker(mid, {
        icon: arrowHead(colour, bearing, cls), interactive: false, keyboard: false
      }));
    }
    return arrows;
  }

  function arrowHead(colour, bearing, cls) {
    var ns = "http://www.w3.org/2000/svg";
    var svg = document.createElementNS(ns, "svg");
    svg.setAttribute("width", "16");
    svg.setAttribute("height", "16");
    svg.setAttribute("viewBox", "-8 -8 16 16");
    var head = document.createElementNS(ns, "path");
    head.setAttribute("d", "M0,-6 L5,5 L0,2 L-5,5 Z");
    head.setAttribute("fill", colour);
    head.setAttribute("stroke", "#000");
    head.setAttribute("stroke-width", "0.5");
    head.setAttribute("transform", "rotate(" + bearing + ")");
    svg.appendChild(head);
    return L.divIcon({ html: svg, className: "mp-arrow" + cls, iconSize: [16, 16],
      iconAnchor: [8, 8] });
  }

  function vehicleLayer(v, k) {
    var group = L.layerGroup(), cls = " mp-v" + k;
    ofKind("predicted_route", v.id).forEach(function (f) {
      group.addLayer(L.polyline(f.geometry.coordinates.map(ll), {
        color: v.colour, weight: 1.5, dashArray: "8 5", opacity: 0.8, className: "mp-route" + cls
      }));
    });
    ofKind("track", v.id).forEach(function (f) {
      var line = L.polyline(f.geometry.coordinates.map(ll), {
        color: v.colour, weight: 3, className: "mp-track" + cls
      }).bindPopup(popupTable("vehicle " + v.id + " track", [
        ["track", v.track_km.toFixed(1) + " km"], ["predicted", v.predicted_km.toFixed(1) + " km"]
      ]));
      group.addLayer(line);
      directionArrows(line.getLatLngs(), v.colour, cls).forEach(function (a) {
        group.addLayer(a);
      });
      bounds.extend(line.getBounds());
    });
    if (v.flown.length > 1) {
      group.addLayer(L.polyline(v.flown, {
        color: v.colour, weight: 1.2, dashArray: "2 4", interactive: false, className: "mp-flown" + cls
      }));
    }
    ofKind("waypoint", v.id).forEach(function (f) {
      var p = f.properties, rows = [["index", p.index]];
      if (p.task !== undefined) rows.push(["on task", p.task]);
      group.addLayer(L.circleMarker(ll(f.geometry.coordinates), {
        radius: 3, color: v.colour, weight: 1.2, fillColor: "#fff", fillOpacity: 1,
        className: "mp-waypoint" + cls
      }).bindPopup(popupTable("vehicle " + v.id + " waypoint " + p.index, rows)));
    });
    ofKind("vehicle_start").filter(function (f) { return f.properties.id === v.id; })
      .forEach(function (f) {
        var at = ll(f.geometry.coordinates);
        var start = L.marker(at, { icon: arrowIcon(v.colour, v.heading_deg, cls), keyboard: false });
        start.bindPopup(popupTable("vehicle " + v.id + " start", [
          ["heading", v.heading_deg === null ? "free" : v.heading_deg + "\u00b0"],
          ["tasks", v.tasks.length ? v.tasks.join(", ") : "none"],
          ["waypoints", v.waypoints]
        ]));
        start.bindTooltip(el("span", "V" + v.id), {
          permanent: true, direction: "bottom", offset: [0, 8], className: "mp-label"
        });
        group.addLayer(start);
        bounds.extend(at);
      });
    overlays.push(["vehicle " + v.id + ": " + plural(v.tasks.length, "task"), group]);
    return group;
  }

  var colourOf = {};
  data.vehicles.forEach(function (v) { colourOf[v.id] = v.colour; });

  function taskRows(f, t) {
    var p = f.properties, rows = [["score", p.score]];
    if (t.unassigned !== undefined) {
      rows.push(["unassigned", t.unassigned, true]);
    } else {
      rows.push(["vehicle", p.vehicle]);
      rows.push(["order", p.order + " of " + t.of]);
      rows.push(["arrival (predicted)", seconds(t.arrival_s)]);
      if (t.miss_m !== undefined) {
        var miss = t.miss_m === null ? "never reached" : t.miss_m.toFixed(1) + " m";
        rows.push(["flown miss", miss + " (radius " + t.radius_m + " m)", !t.within]);
        rows.push(["flown arrival", seconds(t.flown_time_s)]);
      }
    }
    var c = f.geometry.coordinates;
    rows.push(["lat, lon", c[1].toFixed(6) + ", " + c[0].toFixed(6)]);
    rows.push(["local x, y", t.x_m.toFixed(0) + ", " + t.y_m.toFixed(0) + " m"]);
    return rows;
  }

  function taskLayers() {
    var tasks = L.layerGroup(), unassigned = L.layerGroup();
    ofKind("task").forEach(function (f) {
      var p = f.properties, t = data.tasks[p.id], free = t.unassigned !== undefined;
      var colour = free ? UNASSIGNED : colourOf[p.vehicle];
      var marker = L.circleMarker(ll(f.geometry.coordinates), {
        radius: 7, color: t.within === false ? MISS : "#000", weight: t.within === false ? 3 : 1,
        fillColor: colour, fillOpacity: 0.95, dashArray: free ? "3 2" : null,
        className: "mp-task" + (free ? " mp-unassigned" : ""), pane: "mp-tasks"
      });
      marker.bindPopup(popupTable("task " + p.id, taskRows(f, t)), { minWidth: 220 });
      marker.bindTooltip(el("span", free ? p.id + " unassigned" : p.id + " v" + p.vehicle + "#" + p.order), {
        permanent: true, direction: "right", offset: [8, 0], className: "mp-label"
      });
      // The task's id on its element, for a reader's stylesheet or a test, never as markup.
      marker.on("add", function () { marker.getElement().setAttribute("data-task", p.id); });
      (free ? unassigned : tasks).addLayer(marker);
      bounds.extend(marker.getLatLng());
    });
    overlays.push(["tasks", tasks]);
    if (unassigned.getLayers().length) overlays.push(["unassigned tasks", unassigned]);
  }

  function swatch(draw) {
    var ns = "http://www.w3.org/2000/svg";
    var svg = document.createElementNS(ns, "svg");
    svg.setAttribute("width", "28");
    svg.setAttribute("height", "14");
    draw(svg, function (tag, attrs) {
      var node = document.createElementNS(ns, tag);
      Object.keys(attrs).forEach(function (k) { node.setAttribute(k, attrs[k]); });
      svg.appendChild(node);
    });
    return svg;
  }

  function line(dash, width) {
    return function (svg, add) {
      add("line", { x1: 1, y1: 7, x2: 27, y2: 7, stroke: "#333", "stroke-width": width,
        "stroke-dasharray": dash });
    };
  }

  function legendRows() {
    var rows = data.vehicles.map(function (v) {
      return [swatch(function (svg, add) {
        add("line", { x1: 1, y1: 7, x2: 27, y2: 7, stroke: v.colour, "stroke-width": 4 });
      }), "vehicle " + v.id + " (" + plural(v.tasks.length, "task") + ", " +
        v.track_km.toFixed(1) + " km)"];
    });
    return rows.concat([
      [swatch(function (svg, add) {
        add("line", { x1: 1, y1: 7, x2: 27, y2: 7, stroke: "#333", "stroke-width": 3 });
        add("path", { d: "M20,7 L12,3 L14,7 L12,11 Z", fill: "#333" });
      }), "smoothed track, the way it is flown"],
      [swatch(line("8 5", 1.5)), "predicted route"],
      [swatch(line("2 4", 1.2)), "flown by the guidance model"],
      [swatch(function (svg, add) {
        add("circle", { cx: 14, cy: 7, r: 3, fill: "#fff", stroke: "#333" });
      }), "waypoint"],
      [swatch(function (svg, add) {
        add("circle", { cx: 14, cy: 7, r: 6, fill: "#bbb", stroke: "#000" });
      }), "task (click: details)"],
      [swatch(function (svg, add) {
        add("circle", { cx: 14, cy: 7, r: 6, fill: UNASSIGNED, stroke: "#000",
          "stroke-dasharray": "3 2" });
      }), "unassigned task"],
      [swatch(function (svg, add) {
        add("path", { d: "M4,7 L20,7 M16,3 L22,7 L16,11", stroke: "#333", fill: "none",
          "stroke-width": 2 });
        add("circle", { cx: 5, cy: 7, r: 4, fill: "#fff", stroke: "#000" });
      }), "vehicle start, heading"],
      [swatch(function (svg, add) {
        add("rect", { x: 2, y: 1, width: 24, height: 12, fill: ZONE, "fill-opacity": 0.45,
          stroke: ZONE_EDGE });
      }), "no-fly zone"],
      [swatch(function (svg, add) {
        add("rect", { x: 2, y: 1, width: 24, height: 12, fill: "none", stroke: ZONE_EDGE,
          "stroke-dasharray": "4 3" });
      }), "safety margin (" + data.safety_distance_m / 1000 + " km)"]
    ]);
  }

  function addLegend() {
    var legend = L.control({ position: "bottomright" });
    legend.onAdd = function () {
      var box = el("div", null, "mp-legend");
      box.appendChild(el("h4", "legend"));
      legendRows().forEach(function (row) {
        var r = el("div", null, "row");
        r.appendChild(row[0]);
        r.appendChild(el("span", row[1]));
        box.appendChild(r);
      });
      L.DomEvent.disableClickPropagation(box);
      return box;
    };
    legend.addTo(map);
  }

  map.createPane("mp-tasks").style.zIndex = 450;  // above every track, also one re-shown
  zonesLayers();
  data.vehicles.forEach(vehicleLayer);
  taskLayers();
  var named = {};
  overlays.forEach(function (o) { o[1].addTo(map); named[escapeHtml(o[0])] = o[1]; });
  L.control.layers(null, named, { collapsed: false, position: "topright" }).addTo(map);
  addLegend();
  if (bounds.isValid()) {
    map.fitBounds(bounds, { padding: [24, 24] });
  } else {
    map.setView([0, 0], 2);
  }
  window.mavplanMap = { map: map, data: data };
}());
