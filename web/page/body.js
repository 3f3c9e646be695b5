// The body diagram: the 18 nodes of /api/status as a tree (whole_body at the
// top, the 10 leaves at the bottom), each coloured by its weight. A click
// switches a node off (0) or back on (1); the inputs below set any weight.

const kSvg = 'http://www.w3.org/2000/svg';

function el(name, attrs, parent) {
  const e = document.createElementNS(kSvg, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

// x (leaves spread evenly, parents centred over their children) and depth of each node.
function layout(nodes) {
  const children = new Map(nodes.map((n) => [n.name, []]));
  for (const n of nodes) if (n.parent) children.get(n.parent).push(n.name);
  const pos = new Map();
  let nextLeaf = 0;
  const visit = (name, depth) => {
    const kids = children.get(name);
    if (kids.length === 0) {
      pos.set(name, { x: nextLeaf++, depth });
    } else {
      kids.forEach((k) => visit(k, depth + 1));
      const xs = kids.map((k) => pos.get(k).x);
      pos.set(name, { x: (Math.min(...xs) + Math.max(...xs)) / 2, depth });
    }
  };
  for (const n of nodes) if (!n.parent) visit(n.name, 0);
  return { pos, numLeaves: nextLeaf };
}

function label(name) {
  return name.replace('_body', '').replace('_hand', '').replace('_foot', '').replace('left_', 'L ').replace('right_', 'R ').replace('head_torso', 'head+torso');
}

export class BodyDiagram {
  // onChange() is called after any weight changes.
  constructor(svg, weightsDiv, nodes, onChange) {
    this.svg = svg;
    this.nodes = nodes;
    this.onChange = onChange;
    this.weights = Object.fromEntries(nodes.map((n) => [n.name, 1]));
    this.inputs = new Map();
    const { pos, numLeaves } = layout(nodes);
    const width = 360;
    const dx = width / numLeaves;
    const at = (name) => ({ x: dx / 2 + pos.get(name).x * dx, y: 14 + pos.get(name).depth * 40 });
    svg.replaceChildren();
    for (const n of nodes) {
      if (!n.parent) continue;
      const a = at(n.parent);
      const b = at(n.name);
      el('line', { x1: a.x, y1: a.y, x2: b.x, y2: b.y }, svg);
    }
    this.rects = new Map();
    for (const n of nodes) {
      const p = at(n.name);
      const g = el('g', { class: 'node', 'data-node': n.name, 'data-testid': `node-${n.name}` }, svg);
      const w = Math.min(dx - 2, 60);
      this.rects.set(n.name, el('rect', { x: p.x - w / 2, y: p.y - 9, width: w, height: 18, rx: 3 }, g));
      const t = el('text', { x: p.x, y: p.y + 3, 'text-anchor': 'middle' }, g);
      t.textContent = label(n.name);
      const title = el('title', {}, g);
      title.textContent = n.name;
      g.addEventListener('click', () => this.set(n.name, this.weights[n.name] > 0 ? 0 : 1));
    }
    weightsDiv.replaceChildren();
    for (const n of nodes) {
      const l = document.createElement('label');
      l.textContent = `${n.name} `;
      const input = document.createElement('input');
      Object.assign(input, { type: 'number', min: '0', step: '0.1', value: '1', id: `weight-${n.name}` });
      input.addEventListener('change', () => this.set(n.name, Number(input.value)));
      l.appendChild(input);
      weightsDiv.appendChild(l);
      this.inputs.set(n.name, input);
    }
    this.paint();
  }

  set(name, weight, quiet) {
    this.weights[name] = Number.isFinite(weight) && weight >= 0 ? weight : 0;
    this.inputs.get(name).value = String(this.weights[name]);
    this.paint();
    if (!quiet) this.onChange();
  }

  setAll(weights) {
    for (const n of this.nodes) this.set(n.name, weights[n.name] ?? 0, true);
    this.onChange();
  }

  // Whether a node takes part in the score (a weight above 0).
  effective(name) {
    return this.weights[name] > 0;
  }

  paint() {
    for (const n of this.nodes) {
      const w = this.weights[n.name];
      const shade = Math.round(255 - Math.min(w, 1) * 110);
      this.rects.get(n.name).setAttribute('fill', w > 0 ? `rgb(${shade},${Math.round(shade * 0.9 + 25)},255)` : '#ddd');
    }
  }
}
