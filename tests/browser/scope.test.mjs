// The live scope (flexjoint-run --scope) and its replay in a real browser: Debian's
// chromium, headless, driven by playwright-core. Against the mock HIL (runner/mock-hil):
//
//  1. the page refuses to load without the token (and with a wrong one);
//  2. the plots advance (samples arrive, the canvases change);
//  3. a tuning change (u_max) shows in the tuning log at the period the page reported,
//     and the command log obeys it from that period on; a value the FMU refuses
//     (u_min above u_max) is shown as refused and changes nothing; a value outside the
//     --tune limits is refused by the server;
//  4. the stop button ends the run like SIGINT (exit 130) with the output zeroed;
//  5. the replay of the run's log serves the same page with the tuning event.
//
// Every wait is for a condition (with a generous limit), never a fixed sleep: the
// machine may be loaded. Usage (tests/run, step "browser"):
//
//   node tests/browser/scope.test.mjs --runner target/release/flexjoint-run \
//     --hil-lib target/release/libhil.so --fmu target/fmu/UdeSmcController.fmu \
//     [--screenshot docs/scope.png]

import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const args = process.argv.slice(2);
const opt = (name, dflt) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : dflt;
};
const RUNNER = path.resolve(opt('--runner', 'target/release/flexjoint-run'));
const HIL = path.resolve(opt('--hil-lib', 'target/release/libhil.so'));
const FMU = path.resolve(opt('--fmu', 'target/fmu/UdeSmcController.fmu'));
const SHOT = opt('--screenshot', null);
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const LIMIT = 90_000; // ms, for any one condition

const work = fs.mkdtempSync(path.join(os.tmpdir(), 'scope-browser-'));
const children = [];
let failures = 0;

function check(cond, what) {
  if (cond) {
    console.log(`ok   ${what}`);
  } else {
    console.log(`FAIL ${what}`);
    failures++;
  }
}

/** Start a runner command; resolves with {proc, url} once it printed the URL. */
function startRunner(argv, env) {
  return new Promise((resolve, reject) => {
    const proc = spawn(RUNNER, argv, { env: { ...process.env, ...env }, stdio: ['ignore', 'pipe', 'pipe'] });
    children.push(proc);
    proc.stdoutText = '';
    proc.stderrText = '';
    proc.exited = new Promise((res) => proc.on('exit', (code, sig) => res({ code, sig })));
    const timer = setTimeout(() => reject(new Error('no URL printed:\n' + proc.stderrText)), LIMIT);
    proc.stdout.on('data', (d) => { proc.stdoutText += d; });
    proc.stderr.on('data', (d) => {
      proc.stderrText += d;
      const m = /at (http:\/\/127\.0\.0\.1:\d+\/\?token=[0-9a-f]{32})/.exec(proc.stderrText);
      if (m && !proc.url) {
        proc.url = m[1];
        clearTimeout(timer);
        resolve(proc);
      }
    });
    proc.on('exit', () => reject(new Error('the runner exited:\n' + proc.stderrText)));
  });
}

function waitExit(proc, ms) {
  return Promise.race([proc.exited, new Promise((r) => setTimeout(() => r(null), ms))]);
}

function csv(file) {
  const lines = fs.readFileSync(file, 'utf8').split('\n').filter((l) => l && !l.startsWith('#'));
  const names = lines[0].split(',');
  return { names, rows: lines.slice(1).map((l) => l.split(',')) };
}

async function main() {
  const log = path.join(work, 'log.csv');
  const state = path.join(work, 'state.txt');
  const run = await startRunner([
    '--fmu', FMU, '--backend', 'hil', '--volts-per-amp', '1.0', '--hil-lib', HIL,
    '--log', log, '--quiet', '--no-rt',
    // a loaded machine stalls a normal-priority loop: skip, never trip (not what is tested)
    '--max-skip', '100000', '--max-overruns', '1000000',
    '--reference', 'square:0.5:4',
    '--scope', '127.0.0.1:0',
    '--tune', 'u_max=0.1..0.94', '--tune', 'u_min=-0.94..0.5', '--tune', 'k=1..50',
  ], { MOCK_HIL_STATE: state });
  const base = new URL(run.url).origin;
  const token = new URL(run.url).searchParams.get('token');
  console.log(`runner at ${base}`);

  const ctx = await chromium.launchPersistentContext(path.join(work, 'profile'), {
    executablePath: CHROMIUM,
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
    viewport: { width: 1400, height: 1000 },
  });
  try {
    const page = ctx.pages()[0] || (await ctx.newPage());
    page.setDefaultTimeout(LIMIT);
    const external = [];
    const servers = [base];
    page.on('request', (r) => { if (!servers.some((o) => r.url().startsWith(o + '/'))) external.push(r.url()); });

    // 1. no token, a wrong token
    let resp = await page.goto(base + '/');
    check(resp.status() === 401, `no token: HTTP ${resp.status()} (401)`);
    check(!(await page.content()).includes('app.js'), 'no token: not the page');
    resp = await page.goto(base + '/?token=' + '0'.repeat(32));
    check(resp.status() === 403, `wrong token: HTTP ${resp.status()} (403)`);
    resp = await page.goto(base + '/api/state');
    check(resp.status() === 401, `state without the token: HTTP ${resp.status()} (401)`);

    // 2. the page, the plots advancing
    resp = await page.goto(run.url);
    check(resp.status() === 200, 'with the token: the page');
    await page.waitForFunction(() => window.scope && window.scope.received > 1500);
    const a = await page.evaluate(() => ({ k: window.scope.lastK, frames: window.scope.frames, png: document.querySelector('canvas').toDataURL() }));
    await page.waitForFunction((k) => window.scope.lastK > k + 1000, a.k);
    await page.waitForFunction((f) => window.scope.frames > f + 5, a.frames);
    const b = await page.evaluate(() => ({ k: window.scope.lastK, png: document.querySelector('canvas').toDataURL() }));
    check(b.k > a.k + 1000, `samples advance (period ${a.k} -> ${b.k})`);
    check(a.png !== b.png, 'the plot canvas changed');
    check((await page.textContent('#state')) === 'running', 'state: running');

    // 3. tuning: out of the limits (refused by the server), u_max (applied), u_min above
    //    u_max (refused by the FMU)
    await page.fill('#tune-k', '100');
    await page.click('#set-k');
    await page.waitForFunction(() => document.querySelector('#tune-status').dataset.status === 'refused');
    check((await page.textContent('#tune-status')).includes('outside the limits'), 'k = 100: refused (outside --tune k=1..50)');

    await page.fill('#tune-u_max', '0.3');
    await page.click('#set-u_max');
    await page.waitForFunction(() => {
      const s = document.querySelector('#tune-status').dataset;
      return s.status === 'applied';
    });
    const applied = await page.evaluate(() => ({ ...document.querySelector('#tune-status').dataset }));
    const K = Number(applied.k);
    check(Number.isInteger(K) && K > 0, `u_max = 0.3 applied, the page reports period ${K}`);
    check((await page.textContent('#now-u_max')).includes('0.3'), 'the page shows u_max = 0.3 in force');

    await page.fill('#tune-u_min', '0.4');
    await page.click('#set-u_min');
    await page.waitForFunction(() => document.querySelector('#tune-status').dataset.status === 'refused'
      && document.querySelector('#tune-status').textContent.includes('by the FMU'));
    const refused = await page.evaluate(() => ({ ...document.querySelector('#tune-status').dataset }));
    const why = await page.textContent('#tune-status');
    check(why.includes('must be below u_max[1] = 0.3'), `the FMU's own reason is shown: ${why}`);
    check((await page.textContent('#now-u_min')).includes('-0.94'), 'u_min = 0.4 refused by the FMU: u_min still -0.94');
    await page.waitForFunction((id) => document.querySelector(`#events tr.refused[data-id="${id}"]`), refused.id);
    check(true, `the refusal (request ${refused.id}) is in the events table`);

    // let the reference step down and up again under the new limit (its period is 4 s)
    await page.waitForFunction((k) => window.scope.lastK > k + 4500, K);
    if (SHOT) {
      await page.screenshot({ path: SHOT });
      console.log(`screenshot: ${SHOT}`);
    }

    // 4. the stop button
    await page.click('#stop');
    const ex = await waitExit(run, LIMIT);
    check(ex && ex.code === 130, `stop button: the run exited with ${ex && ex.code} (130, as SIGINT)`);
    check(run.stdoutText.includes('stop: stop button (scope page)'), 'stdout: stop: stop button (scope page)');
    const hw = Object.fromEntries(fs.readFileSync(state, 'utf8').trim().split(/\s+/).map((kv) => kv.split('=')));
    check(hw.output_v === '0' && hw.closed === '1' && hw.watchdog === 'stopped', `hardware: output ${hw.output_v} V, closed ${hw.closed}, watchdog ${hw.watchdog}`);
    await page.waitForFunction(() => document.querySelector('#state').textContent.startsWith('stopped'));
    check((await page.textContent('#state')).includes('output zeroed'), `page: ${await page.textContent('#state')}`);

    // the tuning log and the command log agree with the page
    const tl = csv(path.join(work, 'log.tune.csv'));
    const rowA = tl.rows.find((r) => r[5] === applied.id);
    check(rowA && rowA[0] === String(K) && rowA[2] === 'u_max' && rowA[3] === '0.3' && rowA[4] === 'applied',
      `tuning log: ${rowA && rowA.slice(0, 6).join(',')} (period ${K}, as the page said)`);
    const rowR = tl.rows.find((r) => r[5] === refused.id);
    check(rowR && rowR[2] === 'u_min' && rowR[4] === 'refused', `tuning log: ${rowR && rowR.join(',')}`);
    const { names, rows } = csv(log);
    const it = names.indexOf('t'), iu = names.indexOf('u');
    const h = 1e-3;
    const k = (r) => Math.round(Number(r[it]) / h);
    const before = rows.filter((r) => k(r) < K).map((r) => Number(r[iu]));
    const after = rows.filter((r) => k(r) >= K).map((r) => Number(r[iu]));
    check(Math.max(...before) > 0.3, `before period ${K}: u up to ${Math.max(...before).toFixed(3)} A (> 0.3)`);
    check(after.length > 4000 && Math.max(...after) <= 0.3, `from period ${K} on: u at most ${Math.max(...after)} A (u_max = 0.3)`);
    check(after.some((u) => u === 0.3), 'from then on u saturates at 0.3 A');
    check(Math.min(...after) < -0.3, `u_min unchanged by the refusal: u down to ${Math.min(...after).toFixed(3)} A`);

    // 5. replay of the log
    const rep = await startRunner(['scope', log, '--listen', '127.0.0.1:0'], {});
    servers.push(new URL(rep.url).origin);
    resp = await page.goto(rep.url);
    check(resp.status() === 200, 'replay: the page');
    await page.waitForFunction(() => window.scope.range && window.scope.range.samples > 0);
    const r0 = await page.evaluate(() => window.scope.range);
    check(r0.samples === rows.length, `replay: the whole run (${r0.samples} of ${rows.length} rows)`);
    check((await page.locator(`#events tr[data-k="${K}"][data-status="applied"]`).count()) === 1, `replay: the u_max event at period ${K}`);
    await page.click('#zoom-in');
    await page.click('#zoom-in');
    await page.waitForFunction((s) => window.scope.range.samples < s / 3, r0.samples);
    check(true, 'replay: zoom in');
    resp = await page.goto(new URL(rep.url).origin + '/');
    check(resp.status() === 401, 'replay: no token, refused');
    rep.kill('SIGINT');
    const rex = await waitExit(rep, LIMIT);
    check(rex && rex.code === 0, `replay: Ctrl-C ends it (exit ${rex && rex.code})`);
    check(external.length === 0, `nothing loaded from elsewhere (${external.join(' ')})`);
    void token;
  } finally {
    await ctx.close();
    for (const c of children) if (c.exitCode === null) c.kill('SIGINT');
  }
}

main()
  .catch((e) => { console.log('FAIL ' + (e.stack || e)); failures++; })
  .finally(() => {
    for (const c of children) if (c.exitCode === null) c.kill('SIGINT');
    if (failures === 0) fs.rmSync(work, { recursive: true, force: true });
    else console.log(`kept ${work}`);
    console.log(failures === 0 ? 'browser test: every check passed' : `browser test: ${failures} check(s) failed`);
    process.exitCode = failures === 0 ? 0 : 1;
  });
