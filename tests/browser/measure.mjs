// Does the live scope disturb the loop? (runner/README.md, "Live scope and tuning",
// measured): rounds of real-time runs of the emulated joint at 1 kHz, one after another
// in the same session, each round one run without --scope and one with --scope and N
// tabs of the page drawing in Debian's chromium (headless), opened together once the
// run has started; the loop's own timing from each run's LOG.summary.json, and how
// often each tab drew (the page's frame counter over the run). Prints one table row per
// run as Markdown.
//
// Usage: node tests/browser/measure.mjs RUNNER [--tabs 10] [--rounds 2] [--duration 40]
//   RUNNER: the release flexjoint-run (the controller FMU at its default path,
//   target/fmu/UdeSmcController.fmu)
import { chromium } from 'playwright-core';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const argv = process.argv.slice(2);
const runner = argv[0];
const opt = (name, dflt) => {
  const i = argv.indexOf(name);
  return i > 0 ? Number(argv[i + 1]) : dflt;
};
const [TABS, ROUNDS, DURATION] = [opt('--tabs', 10), opt('--rounds', 2), opt('--duration', 40)];
if (!runner) {
  console.error('usage: node tests/browser/measure.mjs RUNNER [--tabs N] [--rounds N] [--duration S]');
  process.exit(2);
}
const work = fs.mkdtempSync(path.join(os.tmpdir(), 'scope-measure-'));

// Background tabs and occluded windows are not throttled: every tab draws as a visible
// one would (a lab PC's tabs are in windows side by side). Each tab is in a browser
// context of its own: a browser opens at most 6 HTTP/1.1 connections to one site, so
// in one profile only the first 5 or 6 tabs would get their live stream
// (runner/README.md).
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--disable-background-timer-throttling', '--disable-renderer-backgrounding',
    '--disable-backgrounding-occluded-windows'],
});

function run(name, scope) {
  const log = path.join(work, `${name}.csv`);
  const args = ['--duration', String(DURATION), '--quiet', '--max-overruns', '100000',
    '--max-skip', '100000', '--log', log];
  if (scope) args.push('--scope', '127.0.0.1:0');
  const child = spawn(runner, args, { stdio: ['ignore', 'ignore', 'pipe'] });
  let err = '';
  child.stderr.on('data', (d) => { err += d; });
  const exited = new Promise((resolve) => child.on('exit', (code) => resolve(code)));
  const url = new Promise((resolve) => {
    const poll = setInterval(() => {
      const m = /(http:\/\/127\.0\.0\.1:\d+\/\?token=[0-9a-f]+)/.exec(err);
      if (m) { clearInterval(poll); resolve(m[1]); }
    }, 20);
    exited.then(() => { clearInterval(poll); resolve(null); });
  });
  return { log, exited, url, stderr: () => err };
}

function summary(log) {
  const s = JSON.parse(fs.readFileSync(log.replace(/\.csv$/, '.summary.json'), 'utf8')).summary;
  const q = (x) => `${Math.round(x.p50)} / ${Math.round(x.p99)} / ${Math.round(x.max)}`;
  return { late: q(s.timing.wake_up_latency_us), work: q(s.work_us), periods: s.periods, skipped: s.skipped_periods };
}

const rows = [];
for (let round = 1; round <= ROUNDS; round++) {
  // without the scope
  const a = run(`plain-${round}`, false);
  const ca = await a.exited;
  if (ca !== 0) throw new Error(`run without --scope exited ${ca}: ${a.stderr()}`);
  rows.push({ what: 'no `--scope`', ...summary(a.log), tabs: '' });

  // with the scope and TABS tabs, all opened at once
  const b = run(`scope-${round}`, true);
  const url = await b.url;
  if (!url) throw new Error(`no scope URL: ${b.stderr()}`);
  const t0 = Date.now();
  const pages = await Promise.all(Array.from({ length: TABS }, async () => {
    const p = await (await browser.newContext()).newPage();
    await p.goto(url);
    return p;
  }));
  const opened = (Date.now() - t0) / 1000;
  await pages[0].waitForFunction(() => document.querySelector('#state').textContent.startsWith('stopped'),
    null, { timeout: (DURATION + 60) * 1000 });
  const frames = await Promise.all(pages.map((p) => p.evaluate(() => window.scope.frames)));
  const cb = await b.exited;
  if (cb !== 0) throw new Error(`run with --scope exited ${cb}: ${b.stderr()}`);
  await Promise.all(pages.map((p) => p.context().close()));
  const drawn = DURATION - opened;
  const rates = frames.map((f) => f / drawn);
  rows.push({
    what: `\`--scope\`, ${TABS} tabs drawing`,
    ...summary(b.log),
    tabs: `${TABS} tabs open after ${opened.toFixed(1)} s; draws per second per tab `
      + `${Math.min(...rates).toFixed(0)} to ${Math.max(...rates).toFixed(0)} (the page draws when a batch arrives, every 20 ms)`,
  });
}
await browser.close();
fs.rmSync(work, { recursive: true, force: true });

console.log(`${ROUNDS} rounds, ${DURATION} s runs at 1 kHz, ${os.loadavg()[0].toFixed(1)} load average at the end, ${os.cpus().length} CPUs`);
console.log('| run | wake-up latency p50 / p99 / max (us) | loop work p50 / p99 / max (us) | periods (skipped) | the tabs |');
console.log('|---|---|---|---|---|');
for (const r of rows) console.log(`| ${r.what} | ${r.late} | ${r.work} | ${r.periods} (${r.skipped}) | ${r.tabs} |`);
