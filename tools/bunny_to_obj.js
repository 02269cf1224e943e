#!/usr/bin/env node
// Convert the npm `bunny` package (a CommonJS module exporting
// { positions: [[x,y,z],...], cells: [[i,j,k],...] }, 0-based) to Wavefront OBJ.
//
// Usage: node tools/bunny_to_obj.js PATH/TO/bunny/package OUTPUT.obj [--comment TEXT]...
// (the first argument is the unpacked package directory or its index.js;
//  OUTPUT may be "-" for stdout)
'use strict';
const fs = require('fs');
const path = require('path');

const args = process.argv.slice(2);
const comments = [];
const pos = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--comment') comments.push(args[++i]);
  else pos.push(args[i]);
}
if (pos.length !== 2) {
  console.error('usage: bunny_to_obj.js BUNNY_PACKAGE_DIR OUTPUT.obj [--comment TEXT]...');
  process.exit(2);
}
const mod = require(path.resolve(pos[0]));
const { positions, cells } = mod;
if (!Array.isArray(positions) || !Array.isArray(cells)) {
  console.error('bunny_to_obj: module does not export positions/cells arrays');
  process.exit(1);
}
const nv = positions.length;
const out = [];
for (const c of comments) out.push('# ' + c);
for (const p of positions) {
  if (p.length !== 3 || !p.every(Number.isFinite)) {
    console.error('bunny_to_obj: bad position ' + JSON.stringify(p));
    process.exit(1);
  }
  // String(number) is the shortest round-tripping decimal, i.e. the value as given.
  out.push('v ' + p.map(x => (Object.is(x, -0) ? '0' : String(x))).join(' '));
}
cells.forEach((c, k) => {
  for (const i of c) {
    if (!Number.isInteger(i) || i < 0 || i >= nv) {
      console.error(`bunny_to_obj: cell ${k} index ${i} out of range (0..${nv - 1})`);
      process.exit(1);
    }
  }
  out.push('f ' + c.map(i => i + 1).join(' '));
});
const text = out.join('\n') + '\n';
if (pos[1] === '-') process.stdout.write(text);
else fs.writeFileSync(pos[1], text);
console.error(`bunny_to_obj: ${pos[0]} -> ${pos[1]}: ${nv} vertices, ${cells.length} faces`);
